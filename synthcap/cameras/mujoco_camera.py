"""Place MuJoCo cameras from our calibrated :class:`~synthcap.cameras.model.Camera`.

MuJoCo cameras look along their local -z with y up; ours (OpenCV) look along +z with y
down. With ``R``'s rows being our camera axes in world coordinates, MuJoCo's camera x
axis is ``R[0]`` and its y axis is ``-R[1]`` (``xyaxes``), and its position is the
optical centre ``-R^T t``.

Intrinsics are exact, not approximated by ``fovy``: MuJoCo (>= 3.0) accepts
``resolution``, ``sensorsize``, ``focalpixel`` and ``principalpixel``. ``principalpixel``
is the offset of the image centre from the principal point, in pixels, in MuJoCo's
rendered image: with our pixel-centre convention (pixel (0, 0) = centre of the top-left
pixel, so the image centre is at ``(W/2 - 0.5, H/2 - 0.5)``),
``principalpixel = (W/2 - 0.5 - cx, H/2 - 0.5 - cy)``; the sign on both axes was measured
by rendering (tests/test_mujoco_camera.py checks rendered sphere centroids against
:meth:`Camera.project` with ``distort=False``). ``mujoco.Renderer.render()`` returns
row 0 at the top, like our ``v``. Renders are pinhole: apply k1 afterwards with
:func:`synthcap.cameras.distortion.distort_image`.

The sensor size only sets the unit of MuJoCo's stored focal length and principal offset;
any positive pixel pitch gives the same image. Render at the camera's ``width x height``.
MuJoCo's clip planes are ``visual/map znear, zfar`` times the model extent
(``statistic/extent``): a scene must be large enough (or set them) so that points some
metres away are not clipped.
"""

from __future__ import annotations

from typing import Any

from synthcap.cameras.model import Camera

# Nominal pixel pitch (metres) used to express the sensor size; it does not change the image.
PIXEL_PITCH = 5e-6


def mjcf_camera_attributes(camera: Camera) -> dict[str, list[float] | list[int]]:
    """MJCF ``<camera>`` attributes reproducing ``camera`` (distortion excluded).

    Args:
        camera: the calibrated camera.

    Returns:
        ``pos`` (optical centre, world Z-up, m), ``xyaxes`` (MuJoCo camera x and y axes in
        world coordinates), ``resolution`` (px), ``sensorsize`` (m, at :data:`PIXEL_PITCH`),
        ``focalpixel`` and ``principalpixel`` (px), each a list.
    """
    R = camera.R
    return {
        "pos": [float(v) for v in camera.centre],
        "xyaxes": [float(v) for v in R[0]] + [float(-v) for v in R[1]],
        "resolution": [camera.width, camera.height],
        "sensorsize": [camera.width * PIXEL_PITCH, camera.height * PIXEL_PITCH],
        "focalpixel": [camera.fx, camera.fy],
        "principalpixel": [camera.width / 2 - 0.5 - camera.cx, camera.height / 2 - 0.5 - camera.cy],
    }


def camera_xml(camera: Camera, name: str | None = None) -> str:
    """The ``<camera .../>`` element as MJCF text (for hand-written XML templates).

    Args:
        camera: the calibrated camera.
        name: the element's name; None takes ``camera.name``.

    Returns:
        One line of MJCF.
    """
    attrs = " ".join(
        f'{key}="{" ".join(repr(v) for v in value)}"' for key, value in mjcf_camera_attributes(camera).items()
    )
    return f'<camera name="{name or camera.name}" {attrs}/>'


def add_camera(mjcf_model: Any, camera: Camera, name: str | None = None) -> Any:
    """Add a fixed camera to the worldbody of a ``dm_control.mjcf`` model.

    Also raises the model's offscreen buffer (``visual/global offwidth, offheight``) to at
    least the camera's image size, so ``mujoco.Renderer(model, height, width)`` works.

    Args:
        mjcf_model: the ``dm_control.mjcf.RootElement`` to modify.
        camera: the calibrated camera.
        name: the element's name; None takes ``camera.name``.

    Returns:
        The new ``<camera>`` element.
    """
    glob = mjcf_model.visual.get_children("global")
    glob.offwidth = max(glob.offwidth or 0, camera.width)
    glob.offheight = max(glob.offheight or 0, camera.height)
    return mjcf_model.worldbody.add("camera", name=name or camera.name, **mjcf_camera_attributes(camera))

"""Gymnasium environments of synthcap.

``synthcap/MocapReplay-v0`` (:class:`synthcap.envs.mocap_replay.MocapReplayEnv`): a
humanoid replays motion capture in front of virtual cameras and IMUs; the agent's action
is its estimate of the pose, the reward minus its MPJPE. Importing this module registers it
(:func:`register_envs`, idempotent; :func:`register_when_imported`), so ``gymnasium.make("synthcap.envs:synthcap/MocapReplay-v0")``
works from a bare process; this module does not import MuJoCo.

``import synthcap`` registers it too, without importing Gymnasium (and numpy: 0.2 s the command
line need not pay): :func:`register_when_imported` registers at once when Gymnasium is already
loaded, else right after it loads.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys

ENV_ID = "synthcap/MocapReplay-v0"
ENTRY_POINT = "synthcap.envs.mocap_replay:MocapReplayEnv"
# The longest default motion (procedural ROM, 100 s at 60 Hz) ends by termination before
# this; longer user motions are truncated by the TimeLimit wrapper.
MAX_EPISODE_STEPS = 6000


def register_envs() -> None:
    """Register ``synthcap/MocapReplay-v0`` with Gymnasium; calling it again does nothing.

    Also the target of the ``gymnasium.envs`` entry point (the plugin hook of Gymnasium
    0.26-0.29, which calls it inside the ``synthcap`` namespace).
    """
    # The registration module, not ``gymnasium`` itself: an entry-point plugin is called
    # while ``gymnasium`` is still being imported.
    from gymnasium.envs.registration import register, registry

    if ENV_ID in registry:
        return
    register(id=ENV_ID, entry_point=ENTRY_POINT, max_episode_steps=MAX_EPISODE_STEPS)


REGISTRY_MODULE = "gymnasium.envs.registration"


class _RegisterAfterImport(importlib.abc.MetaPathFinder):
    """A finder that finds no module itself: on the first import of :data:`REGISTRY_MODULE`
    it leaves ``sys.meta_path`` and hands back that module's own spec, with a loader that runs
    :func:`register_envs` once the module has executed (``gymnasium`` itself is then still being
    imported, as with the entry-point plugins of Gymnasium 0.26-0.29)."""

    def find_spec(self, name, path, target=None):
        if name != REGISTRY_MODULE:
            return None
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(name, path, target)
        if spec is not None and spec.loader is not None:
            execute = spec.loader.exec_module

            def execute_and_register(module) -> None:
                execute(module)
                register_envs()

            spec.loader.exec_module = execute_and_register  # type: ignore[method-assign]
        return spec


def register_when_imported() -> None:
    """Register ``synthcap/MocapReplay-v0`` now if Gymnasium's registry is loaded, else as soon
    as it loads (the ``import synthcap`` hook: importing synthcap does not import Gymnasium)."""
    if REGISTRY_MODULE in sys.modules:
        register_envs()
    elif not any(isinstance(f, _RegisterAfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _RegisterAfterImport())


register_when_imported()

__all__ = ["ENTRY_POINT", "ENV_ID", "MAX_EPISODE_STEPS", "register_envs", "register_when_imported"]

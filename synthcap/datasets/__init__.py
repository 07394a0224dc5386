"""Real datasets read as the project's one sample type (:mod:`synthcap.data.sample`).

:mod:`.totalcapture`: the TotalCapture dataset (Vicon ground truth, Xsens IMUs, calibrated
video), read, cached as take files, and written back in its own formats.
"""

"""Calibration of the PSVS from its own images: Zhang's method and hand-eye (OpenCV) on a
rendered bench (:mod:`.bench`), a built PSVS's two-view model (:mod:`.built_psvs`), the
calibration file perception reads (:mod:`.files`)."""

"""The canvas a run optimises on (paper 4.1): the clip's frames, masks and tracks cropped to
the object (:mod:`.prepare`), the masks' checks (:mod:`.mask_checks`), the square that follows
the object (:mod:`.follow`) and the clip's own cycle for loops (:mod:`.cycle`)."""

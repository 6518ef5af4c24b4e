"""Frame ranges: which frames of a video a command works on, stated once.

A range is ``[start, stop)`` in the video's own frame numbers (0 = the first frame; ``stop`` is
exclusive, ``None`` = to the end), written ``START:STOP`` on the command line. Trackers and
maskers receive it and decode only those frames; what they return covers exactly the range, and
:class:`dmt_core.data.tracks.Tracks` records its first frame so that any reader can place it.
"""

from __future__ import annotations

from dataclasses import dataclass

from dmt_core.errors import InputError


@dataclass(frozen=True)
class FrameRange:
    """Frames ``[start, stop)`` of a video (``stop`` None: to its end).

    Attributes:
        start: the first video frame, >= 0.
        stop: the frame after the last one, > ``start``; None for the end of the video.
    """

    start: int = 0
    stop: int | None = None

    def __post_init__(self) -> None:
        if self.start < 0:
            raise ValueError(f"a frame range starts at frame 0 or later, got {self.start}")
        if self.stop is not None and self.stop <= self.start:
            raise ValueError(f"frame range {self} is empty: END must be greater than START")

    @classmethod
    def parse(cls, text: str | None) -> FrameRange:
        """``"START:END"``, ``"START:"`` or ``":END"``; empty or None is the whole video.

        Raises:
            ValueError: not of that form, or an empty range.
        """
        if not text:
            return cls()
        start, sep, stop = text.partition(":")
        try:
            if not sep:
                raise ValueError
            return cls(int(start) if start.strip() else 0, int(stop) if stop.strip() else None)
        except ValueError as error:
            if str(error):
                raise
            raise ValueError(f"{text!r} is not START:END (e.g. 0:120)") from None

    def bounds(self, length: int, where: str = "the video") -> tuple[int, int]:
        """(start, stop) of this range in a video of ``length`` frames (``stop`` clipped to it).

        Raises:
            InputError: the range selects no frame of the video.
        """
        stop = length if self.stop is None else min(self.stop, length)
        if self.start >= stop:
            raise InputError(
                f"frames {self} select no frame of {where} ({length} frames); give a range "
                f"within 0:{length}"
            )
        return self.start, stop

    def indices(self, length: int, where: str = "the video") -> range:
        """The video frame numbers of this range in a video of ``length`` frames."""
        return range(*self.bounds(length, where))

    def __str__(self) -> str:
        return f"{self.start}:{'' if self.stop is None else self.stop}"


#: The whole video.
WHOLE = FrameRange()

"""Write a small sample sketch animation (``.dmt``) to try the exporters on.

Until the optimisation pipeline lands this stands in as the input of ``make demo``: three
strokes drifting across a 224 x 224 canvas for two seconds, written in dmt's native format.

    python examples/make_sample_animation.py out/sample.dmt
"""

from __future__ import annotations

import sys
from pathlib import Path

from dmt_core.samples import sample_animation


def main(path: str) -> None:
    animation = sample_animation(strokes=3, degree=6, canvas_size=(224, 224), duration=2.0, fps=6)
    animation.save(Path(path))
    print(path)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python examples/make_sample_animation.py OUTPUT.dmt")
    main(sys.argv[1])

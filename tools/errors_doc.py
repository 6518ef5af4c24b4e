"""Regenerate docs/errors.md from the bad-input table and the messages the commands give.

DMT_ERRORS_LOG=/tmp/errors.jsonl pytest tests/system/test_bad_input.py -k one_line
python tools/errors_doc.py /tmp/errors.jsonl
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.system.test_bad_input import CASES  # noqa: E402

HEAD = """# Errors: what bad input gets

Every command answers a mistake with one line on stderr, `Error: ...`, naming the file or option
and what to do, and exits with **2** for usage mistakes (unknown plugin names and option keys,
values of the wrong type or out of range) or **1** for problems with files and runtime failures.
No traceback is shown unless `dmt --debug ...` (or `DMT_DEBUG=1`). Every command checks its
inputs (files, options, plugins' model files through `validate()`, the masks and tracks a run
will use) before it creates any output path, not even an empty output folder; outputs are written
to a temporary file in the same folder and renamed when complete, so a failure leaves nothing
behind (each case below also asserts that its output path does not exist afterwards).

The table is `tests/system/test_bad_input.py::CASES` (each row is a test, and a test checks that
every case is listed here); regenerate it with `tools/errors_doc.py`. Paths are shortened;
`OUT` is the output the command was given.

| case | command | exit | message |
|---|---|---|---|
"""

TAIL = """
Also tested there: a disk that fills up while an exporter writes (`ENOSPC` half way through the
SVG): one line, exit 1, neither the file nor its temporary left; and `--debug`, which re-raises
the error with its traceback.

Interruption: Ctrl-C or SIGTERM during `dmt run`'s optimisation saves `OUT/checkpoint.npz` and
exits 1 with `interrupted after iteration N; state saved in ...: run the same command with
--resume to continue`; `--resume` continues to exactly the result of an uninterrupted run on CPU
(`tests/core/pipeline/test_pipeline.py`, with a real SIGTERM to a subprocess). Anywhere else (tracking,
exporting, evaluating) the command exits 130 with `interrupted; nothing was written (outputs
appear only when complete): run the command again` (`tests/system/test_interrupt.py`, a real SIGTERM
during tracking).

Numerical trouble: a non-finite loss or gradient undoes the step (the last good coefficients and
Adam state come back), halves the learning rate and tries again; after 5 in a row the run stops,
writes its outputs from the last good state, records `stopped` and `events` in `run.json` and
exits 1 with `optimisation stopped: ...; try a lower --lr` (`tests/core/pipeline/test_recovery.py`).

Untrusted files: nothing dmt reads can run code. Arrays are read with `allow_pickle=False` (and a
tracks file must be a real zip archive); CLIP checkpoints with `torch.load(weights_only=True)` or
safetensors; ONNX models are only parsed and run, and their "external data" (tensors in other
files) is read only from plain file names beside the model, checked before onnx or onnxruntime
opens anything; a self-contained model is handed to onnxruntime as bytes. Exporters build no
path from file content (`tests/core/data/test_untrusted.py`), and the report page loads nothing (its
Content-Security-Policy forbids it; `tests/core/evaluation/test_report.py` records every request Chromium makes).

Fuzzing: `tests/core/data/test_fuzz.py` feeds generated garbage to every reader (tracks npz and raw bytes,
vertex npz / JSON / CSV, query CSV, damaged `.dmt` archives, TOML configs, `-O` strings): only
dmt's own errors (or click's usage errors) may come out. 30 cases each run in the default suite,
2000 each with `pytest -m fuzz` (about a minute).

Limits worth knowing: frames larger than 64 Mpx are refused before they are decoded (image
headers are read with Pillow, video sizes from the container), and so is a mask whose header's
size is not the frames' (a 400 KB PNG can declare 12000 x 12000 pixels); tracks files are read
without unpickling (`allow_pickle=False`, and only real .npz archives), positions marked visible
must be finite, and visible points more than a frame outside the frame are refused as tracks of
another video or size. Configuration files (`--config`, batch manifests) and run records
(`run.json`, read by `dmt eval` and `dmt report`) are read up to 16 MiB and 32 levels of nesting
(`src/dmt_core/data/text_files.py`); vertex CSV and JSON files up to 256 MiB (larger tables: `.npz`). ONNX
files are parsed only up to 2 GiB (protobuf's own limit) and refused before any session when
their graph has over 200 000 nodes or a stored tensor holds other than the bytes its dims
declare (`src/dmt_plugins/onnx_session.py`).

### What an array archive may declare

Tracks and query `.npz` files, vertex `.npz` files, checkpoints, `masks.npz` and the members of
`.dmt` files are read by `dmt_core.data.archive.ArrayArchive`, which reads every `.npy` member's
header (at most 10 000 bytes of it) from the zip before anything is decompressed and refuses the
file, naming what it declares (`tracks file 'x.npz': positions.npy declares 100000 x 10000 x 2
float32 (7.5 GiB); dmt accepts at most 2.0 GiB per array`), when:

| limit | value | why |
|---|---|---|
| members | 64 | dmt's own files hold at most 12; a zip of thousands of members costs memory for its directory alone |
| one array | 2 GiB | 100 000 frames x 2 500 points of float32 positions; anything larger does not fit the pipeline anyway |
| all arrays | 4 GiB | two arrays at the per-array limit |
| expansion | 200:1, for arrays over 64 MiB | real numeric data compresses 1-20:1; zeros deflate about 1000:1, which is how a 1 MB file declares gigabytes. A real array that compresses better is saved uncompressed (`numpy.savez`), where the file's size bounds the memory |
| text members (`header.json`) | 16 MiB | a `.dmt` header is a few KB |
| header vs data | equal | a member whose header declares more or fewer bytes than the zip holds for it is truncated or forged (so is one whose compressed size exceeds the file) |
| Python objects | none | they need unpickling, which dmt never does |

An accepted member is then decompressed to exactly its declared bytes, so what a file can cost
is bounded by what was accepted: refusing a 128 MiB bomb of 130 KB, or a 12000 x 12000 mask,
costs under 16 MiB of peak RSS above reading a real file of the same kind
(`tests/core/data/test_archive.py`, `tests/core/data/test_hostile_files.py`: each kind in a subprocess).
"""  # noqa: E501 (a Markdown table: one row a line)


def shorten(text: str) -> str:
    return re.sub(r"/tmp/pytest-of-[^/]+/pytest-\d+/[^/' ]+/", "", text)


def placeholder(match: re.Match[str]) -> str:
    name = match.group(1)
    stem, _, suffix = name.rpartition("_")
    suffixes = ("mp4", "npz", "dmt", "onnx", "toml", "svg", "png")
    return f"{stem}.{suffix}" if suffix in suffixes else name


def main(log: Path) -> None:
    case_of = {command: case for case, command, *_ in CASES}
    rows = []
    for line in log.read_text().splitlines():
        command, code, message = json.loads(line)
        shown = re.sub(
            r"\{(\w+)\}", placeholder, command.replace("{root}/", "").replace("{out}", "OUT")
        )
        message = shorten(message).replace("|", "\\|")
        rows.append(f"| `{case_of[command]}` | `dmt {shown}` | {code} | {message} |")
    (ROOT / "docs" / "errors.md").write_text(HEAD + "\n".join(rows) + "\n" + TAIL)


if __name__ == "__main__":
    main(Path(sys.argv[1]))

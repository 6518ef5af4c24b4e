"""Bad input, every command: one table, one line each (docs/errors.md lists the same cases).

Every case must end with exit code 2 (a usage mistake: names, options, values) or 1 (a file or
runtime problem), a one-line message naming the file or option, no traceback, and no output
left behind.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import SketchAnimation
from dmt_core.testing import samples
from tests.support import REPO


def _write_mp4(path: Path, frames: list[np.ndarray], fps: float = 8) -> Path:
    height, width = frames[0].shape[:2] if frames else (64, 64)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    root = tmp_path_factory.mktemp("bad")
    frames, masks = samples.write_demo_clip(root / "clip", frames=6, size=64)
    images = [cv2.imread(str(p)) for p in sorted(frames.iterdir())]
    good_mp4 = _write_mp4(root / "good.mp4", images)
    data = good_mp4.read_bytes()
    (root / "truncated.mp4").write_bytes(data[: len(data) // 3])
    (root / "text.mp4").write_text("this is not a video\n")
    _write_mp4(root / "empty.mp4", [])  # a container with no frames (or no file at all)
    if not (root / "empty.mp4").exists():
        (root / "empty.mp4").write_bytes(b"")
    (root / "empty_dir").mkdir()
    (root / "one").mkdir()
    cv2.imwrite(str(root / "one" / "0.png"), images[0])
    (root / "huge").mkdir()
    # 40000 x 40000 pixels of one colour: a small file that would need 4.5 GiB decoded.
    from PIL import Image

    Image.new("L", (40000, 40000), 255).save(root / "huge" / "0.png", optimize=False)
    Image.new("L", (40000, 40000), 255).save(root / "huge" / "1.png", optimize=False)
    (root / "masks_dup").mkdir()
    for name in ("0.png", "00000.png"):
        (root / "masks_dup" / name).write_bytes((masks / "00000.png").read_bytes())
    (root / "masks_later").mkdir()
    (root / "masks_later" / "00005.png").write_bytes((masks / "00005.png").read_bytes())
    cv2.imwrite(str(root / "mask_empty.png"), np.zeros((64, 64), np.uint8))
    cv2.imwrite(
        str(root / "mask_grey.png"), np.tile(np.linspace(0, 255, 64), (64, 1)).astype(np.uint8)
    )
    (root / "empty_keys").mkdir()  # keyframes that all say "no object": nothing to follow
    cv2.imwrite(str(root / "empty_keys" / "00002.png"), np.zeros((64, 64), np.uint8))
    (root / "masks_small").mkdir()
    for p in sorted(masks.iterdir()):
        small = cv2.resize(cv2.imread(str(p), cv2.IMREAD_GRAYSCALE), (32, 32))
        cv2.imwrite(str(root / "masks_small" / p.name), small)
    tracks = np.tile(np.array([[10.0, 10.0], [30.0, 30.0]], np.float32), (6, 1, 1))
    visible = np.ones((6, 2), bool)

    def save_tracks(name: str, **arrays: object) -> None:
        base = {"tracks": tracks, "visible": visible, "fps": 8.0, "size": np.array([64, 64])}
        base.update(arrays)
        np.savez(root / name, **{k: v for k, v in base.items() if v is not None})

    save_tracks("tracks_nan.npz", tracks=np.where(np.arange(2)[None, :, None], np.inf, tracks))
    save_tracks("tracks_shape.npz", tracks=np.zeros((6, 2, 3), np.float32))
    save_tracks("tracks_dtype.npz", tracks=np.full((6, 2, 2), "a"))
    save_tracks("tracks_far.npz", tracks=tracks + 1e7)
    save_tracks("tracks_invisible.npz", visible=np.zeros((6, 2), bool))
    save_tracks("tracks_frames.npz", tracks=tracks[:4], visible=visible[:4])
    np.savez(root / "tracks_pickle.npz", tracks=np.array([{"a": 1}] * 4, dtype=object))
    (root / "tracks_text.npz").write_text("not an archive")
    from tests.support.hostile import bomb, png_bomb

    bomb(root / "tracks_bomb.npz", "tracks", (4096, 4096, 2), {"visible": visible, "fps": 8.0})
    (root / "masks_huge").mkdir()
    png_bomb(root / "masks_huge" / "00000.png", 12000, 12000)
    animation = samples.sample_animation(strokes=2, degree=3, canvas_size=(64, 64))
    animation.save(root / "good.dmt")
    with zipfile.ZipFile(root / "good.dmt") as archive:
        members = {n: archive.read(n) for n in archive.namelist()}
    header = json.loads(members["header.json"])
    header["format_version"] = 99
    members["header.json"] = json.dumps(header).encode()
    with zipfile.ZipFile(root / "newer.dmt", "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    (root / "not.onnx").write_text("not a model")
    from tests.support.onnx_models import export_template_tracker, export_wrong_model

    export_wrong_model(root / "wrong.onnx")
    export_template_tracker(root / "tracker.onnx")  # GridSample & co: not in clip-onnx's runner
    (root / "existing").mkdir()
    (root / "existing" / "animation.dmt").write_bytes((root / "good.dmt").read_bytes())
    (root / "existing.svg").write_text("<svg/>")
    (root / "config.toml").write_text("[exporter\nname=")
    (root / "run_key.toml").write_text("[run]\nstrokez = 4\n")
    (root / "nested.toml").write_text("[run]\nweights = " + "[" * 5000 + "]" * 5000 + "\n")
    (root / "batch_tables.toml").write_text("[clips]\nvideo = 1\n")
    (root / "batch_reserved.toml").write_text(f'[[clip]]\nvideo = "{frames}"\nforce = true\n')
    (root / "batch_option.toml").write_text(f'[[clip]]\nvideo = "{frames}"\nstrokez = 4\n')
    (root / "batch_missing.csv").write_text("video,strokes\nnowhere.mp4,4\n")
    (root / "batch_one.toml").write_text(f'[[clip]]\nvideo = "{frames}"\n')
    paths = {p.name.replace(".", "_"): str(p) for p in root.iterdir()}
    paths["frames"], paths["masks"], paths["root"] = str(frames), str(masks), str(root)
    return paths


FAST = "--iterations 2 --strokes 2 --size 32 -q"
# (id, command line with {file} placeholders, exit code, fragment of the message)
CASES = [
    ("run-missing", "run {root}/missing.mp4 -o {out}", 1, "does not exist"),
    ("run-empty-dir", "run {empty_dir} -o {out}", 1, "no images"),
    ("run-truncated-mp4", "run {truncated_mp4} -o {out} " + FAST, 1, "truncated.mp4"),
    ("run-text-mp4", "run {text_mp4} -o {out}", 1, "text.mp4"),
    ("run-0-frames", "run {empty_mp4} -o {out}", 1, "empty.mp4"),
    ("run-1-frame", "run {one} -o {out} " + FAST, 1, "at least 2"),
    ("run-huge-frames", "run {huge} -o {out} " + FAST, 1, "downscale"),
    ("run-masks-size", "run {frames} --masks {masks_small} -o {out} " + FAST, 1, "masks_small"),
    (
        "run-mask-empty",
        "run {frames} --mask {mask_empty_png} -o {out} " + FAST,
        1,
        "marks no pixel",
    ),
    ("run-mask-grey", "run {frames} --mask {mask_grey_png} -o {out} " + FAST, 1, "not binary"),
    ("run-mask-missing", "run {frames} --mask {root}/nope.png -o {out} " + FAST, 1, "nope.png"),
    (
        "run-mask-and-masks",
        "run {frames} --mask {mask_empty_png} --masks {masks} -o {out}",
        2,
        "not both",
    ),
    (
        "run-masks-duplicate",
        "run {frames} --masks {masks_dup} -o {out} " + FAST,
        1,
        "two masks for frame 0",
    ),
    (
        "run-masks-outside-range",
        "run {frames} --masks {masks_later} --frames 0:3 -o {out} " + FAST,
        1,
        "no keyframe mask lies in frames 0:3",
    ),
    ("run-tracks-nan", "run {frames} --tracks {tracks_nan_npz} -o {out} " + FAST, 1, "finite"),
    (
        "run-tracks-shape",
        "run {frames} --tracks {tracks_shape_npz} -o {out} " + FAST,
        1,
        "tracks_shape.npz",
    ),
    (
        "run-tracks-dtype",
        "run {frames} --tracks {tracks_dtype_npz} -o {out} " + FAST,
        1,
        "tracks_dtype.npz",
    ),
    ("run-tracks-far", "run {frames} --tracks {tracks_far_npz} -o {out} " + FAST, 1, "outside"),
    (
        "run-tracks-invisible",
        "run {frames} --tracks {tracks_invisible_npz} -o {out} " + FAST,
        1,
        "no track is visible",
    ),
    (
        "run-tracks-frames",
        "run {frames} --tracks {tracks_frames_npz} -o {out} " + FAST,
        1,
        "the tracks cover video frames 0-3 but frame 4 is needed",
    ),
    (
        "run-tracks-pickle",
        "run {frames} --tracks {tracks_pickle_npz} -o {out} " + FAST,
        1,
        "tracks_pickle.npz",
    ),
    (
        "run-tracks-text",
        "run {frames} --tracks {tracks_text_npz} -o {out} " + FAST,
        1,
        "tracks_text.npz",
    ),
    ("run-unknown-tracker", "run {frames} --tracker nope -o {out}", 2, "nope"),
    ("run-unknown-option", "run {frames} -O tracker.nope=1 -o {out}", 2, "nope"),
    ("run-option-type", "run {frames} -O tracker.points=many -o {out}", 2, "points"),
    ("run-option-range", "run {frames} -O tracker.points=0 -o {out}", 2, "points"),
    ("run-0-strokes", "run {frames} --strokes 0 -o {out}", 2, "--strokes"),
    ("run-negative-iterations", "run {frames} --iterations -1 -o {out}", 2, "--iterations"),
    ("run-fps-0", "run {frames} --fps 0 -o {out}", 2, "--fps"),
    ("run-existing-output", "run {frames} -o {existing} " + FAST, 1, "--force"),
    ("run-bad-config", "run {frames} --config {config_toml} -o {out}", 2, "config.toml"),
    (
        "run-config-nested",
        "run {frames} --config {nested_toml} -o {out}",
        2,
        "more than 32 levels deep",
    ),
    (
        "run-tracks-bomb",
        "run {frames} --tracks {tracks_bomb_npz} -o {out} " + FAST,
        1,
        "decompression bomb",
    ),
    (
        "run-masks-huge",
        "run {frames} --masks {masks_huge} -o {out} " + FAST,
        1,
        "is 12000x12000 but the frames are 64x64",
    ),
    (
        "run-config-unknown-setting",
        "run {frames} --config {run_key_toml} -o {out}",
        2,
        "run_key.toml' [run]: RunConfig has no option 'strokez'",
    ),
    (
        "run-reveal-too-long",
        "run {frames} -o {out} --exporter lottie -O exporter.reveal=60 " + FAST,
        1,
        "give a shorter reveal",
    ),
    (
        "run-loop-basis",
        "run {frames} --loop --basis power -o {out}",
        2,
        "loop needs the periodic basis",
    ),
    ("run-loop-follow", "run {frames} --loop --crop follow -o {out}", 2, "one square canvas"),
    ("run-range-outside", "run {frames} --frames 40:50 -o {out}", 1, "select no frame"),
    ("run-range-empty", "run {frames} --frames 5:2 -o {out}", 2, "END must be greater"),
    (
        "run-masks-and-masker",
        "run {frames} --masks {masks} --masker tracks -o {out}",
        2,
        "cannot be combined",
    ),
    (
        "run-onnx-not-onnx",
        "run {frames} --tracker onnx -O tracker.model={not_onnx} -o {out} " + FAST,
        1,
        "not.onnx",
    ),
    (
        "run-onnx-wrong-io",
        "run {frames} --tracker onnx -O tracker.model={wrong_onnx} -o {out} " + FAST,
        1,
        "wrong.onnx",
    ),
    (
        "run-clip-not-onnx",
        "run {frames} --encoder clip-onnx -O encoder.model={not_onnx} -o {out} " + FAST,
        1,
        "not.onnx",
    ),
    (
        "run-clip-unsupported-ops",
        "run {frames} --encoder clip-onnx -O encoder.model={tracker_onnx} -o {out} " + FAST,
        1,
        "GridSample",
    ),
    (
        "run-masker-not-onnx",
        "run {frames} --masker onnx -O masker.model={not_onnx} -o {out} " + FAST,
        1,
        "not.onnx",
    ),
    ("export-newer-version", "export {newer_dmt} --exporter svg -o {out}.svg", 1, "version"),
    ("export-not-dmt", "export {text_mp4} --exporter svg -o {out}.svg", 1, "text.mp4"),
    ("export-existing", "export {good_dmt} --exporter svg -o {existing_svg}", 1, "--force"),
    (
        "export-unwritable",
        "export {good_dmt} --exporter svg -o {root}/no/such/dir/a.svg",
        1,
        "a.svg",
    ),
    ("export-fps-0", "export {good_dmt} --exporter svg --fps-out 0 -o {out}.svg", 2, "--fps-out"),
    ("export-unknown-exporter", "export {good_dmt} --exporter nope -o {out}.svg", 2, "nope"),
    (
        "export-placement-unrecorded",
        "export {good_dmt} --exporter svg --placement video -o {out}.svg",
        1,
        "run `dmt run` again",
    ),
    (
        "export-placement-unknown",
        "export {good_dmt} --exporter svg --placement page -o {out}.svg",
        2,
        "--placement",
    ),
    (
        "export-overlay-unrecorded",
        "export {good_dmt} --exporter overlay -o {out}.mp4",
        1,
        "does not record",
    ),
    (
        "export-overlay-colour",
        "export {good_dmt} --exporter overlay -O exporter.colour=red -o {out}.mp4",
        1,
        "#RRGGBB",
    ),
    (
        "export-colour-bad",
        "export {good_dmt} --exporter svg -O exporter.colour=#000000,red -o {out}.svg",
        1,
        "colour 'red' is not #RRGGBB",
    ),
    (
        "export-mp4-transparent",
        "export {good_dmt} --exporter mp4 -O exporter.background=transparent -o {out}.mp4",
        1,
        "no transparency",
    ),
    (
        "export-sticker-page",
        "export {good_dmt} --exporter sticker -O exporter.background=#ffffff -o {out}.tgs",
        1,
        "Telegram refuses solid layers",
    ),
    (
        "export-sticker-budget",
        "export {good_dmt} --exporter sticker -O exporter.max_bytes=100000 -o {out}.tgs",
        2,
        "max_bytes",
    ),
    (
        "export-reveal-too-long",
        "export {good_dmt} --exporter lottie -O exporter.reveal=60 -o {out}.json",
        1,
        "give a shorter reveal",
    ),
    ("track-missing", "track {root}/missing.mp4 -o {out}.npz", 1, "does not exist"),
    ("track-text-mp4", "track {text_mp4} -o {out}.npz", 1, "text.mp4"),
    # Usage mistakes come before any decoding: the name, not the damaged video, is reported.
    (
        "track-typo-before-video",
        "track {text_mp4} --tracker typo -o {out}.npz",
        2,
        "unknown tracker 'typo'",
    ),
    (
        "run-typo-before-video",
        "run {text_mp4} --encoder typo -o {out}",
        2,
        "unknown encoder 'typo'",
    ),
    (
        "run-zero-weights",
        "run {frames} -o {out} --weight semantic=0 --weight geometric=0 --weight consistency=0 "
        "--weight outside=0",
        1,
        "every loss weight is 0",
    ),
    ("track-masks-size", "track {frames} --masks {masks_small} -o {out}.npz", 1, "masks_small"),
    (
        "mask-box-outside",
        "mask {frames} --box 100,100,140,140 -o {out}",
        1,
        "lies outside the 64x64 frame",
    ),
    (
        "mask-box-frame-missing",
        "mask {frames} --box 10,10,40,40@99 -o {out}",
        1,
        "which is not in frames 0:6",
    ),
    (
        "mask-clicks-contradict",
        "mask {frames} --box 10,10,40,40 --point +20,20 --point -21,21 -o {out}",
        1,
        "contradict each other",
    ),
    ("run-box-malformed", "run {frames} --box 10,10 -o {out}", 1, "is not X0,Y0,X1,Y1"),
    (
        "mask-sam-no-files",
        "mask {frames} --masker sam --mask {masks}/00000.png -o {out}",
        1,
        "needs both segmenter files",
    ),
    (
        "mask-sam-not-onnx",
        "mask {frames} --masker sam --mask {masks}/00000.png -O "
        "masker.encoder={not_onnx} -O masker.decoder={not_onnx} -o {out}",
        1,
        "is not an ONNX model",
    ),
    (
        "mask-sam-wrong-io",
        "mask {frames} --masker sam --mask {masks}/00000.png -O "
        "masker.encoder={wrong_onnx} -O masker.decoder={wrong_onnx} -o {out}",
        1,
        "must return feature maps",
    ),
    (
        "mask-sam-no-keyframe",
        "mask {frames} --masker sam -O masker.encoder={wrong_onnx} "
        "-O masker.decoder={wrong_onnx} -o {out}",
        1,
        "needs either a first-frame mask",
    ),
    (
        "mask-keyframes-all-empty",
        "mask {frames} --masks {empty_keys} -o {out}",
        1,
        "every keyframe mask in",
    ),
    (
        "mask-preview-existing",
        "mask {frames} --masks {masks} -o {out} --preview {existing_svg}",
        1,
        "--force",
    ),
    ("mask-existing", "mask {frames} --masks {masks} -o {existing}", 1, "--force"),
    ("track-range-outside", "track {frames} --frames 9: -o {out}.npz", 1, "select no frame"),
    ("eval-newer-version", "eval {newer_dmt} --video {frames}", 1, "version"),
    (
        "eval-tracks-pickle",
        "eval {good_dmt} --video {frames} --tracks {tracks_pickle_npz}",
        1,
        "tracks_pickle.npz",
    ),
    ("report-no-run", "report {empty_dir}", 1, "no animation.dmt"),
    ("batch-missing", "batch {root}/nowhere -o {out}", 2, "does not exist"),
    ("batch-not-a-manifest", "batch {text_mp4} -o {out}", 1, "nor a .toml / .csv manifest"),
    ("batch-no-clips", "batch {masks} -o {out}", 1, "holds no clips"),
    ("batch-manifest-tables", "batch {batch_tables_toml} -o {out}", 1, "[[clip]]"),
    ("batch-manifest-reserved", "batch {batch_reserved_toml} -o {out}", 1, "sets force"),
    ("batch-manifest-missing-video", "batch {batch_missing_csv} -o {out}", 1, "does not exist"),
    (
        "batch-manifest-unknown-option",
        "batch {batch_option_toml} -o {out}",
        1,
        "unknown dmt run option 'strokez'",
    ),
    ("batch-run-option-value", "batch {batch_one_toml} -o {out} -- --strokes 0", 1, "strokes"),
    # Port 1 (tcpmux) is closed on any machine these tests run on: refused at once.
    (
        "batch-address-refused",
        "batch {batch_one_toml} -o {out} --address 127.0.0.1:1",
        1,
        "no Ray cluster answers",
    ),
    (
        "batch-address-malformed",
        "batch {batch_one_toml} -o {out} --address head-node",
        1,
        "is not auto, HOST:PORT",
    ),
    (
        "export-clip-not-weights",
        "encoder export-clip {text_mp4} -o {out}.onnx",
        1,
        "neither a torch file",
    ),
    ("plugins-unknown", "plugins nope", 2, "nope"),
]


@pytest.mark.parametrize(
    ("command", "code", "fragment"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_bad_input_gets_one_line(files, tmp_path: Path, command: str, code: int, fragment: str):
    out = tmp_path / "out"
    args = command.format(out=out, **files).split()
    result = CliRunner().invoke(cli, args)
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"{type(result.exception).__name__}: {result.exception}"
    )
    assert result.exit_code == code, result.output
    message = [line for line in result.output.splitlines() if line.strip()]
    assert "Traceback" not in result.output
    assert message and fragment in message[-1], result.output
    if os.environ.get("DMT_ERRORS_LOG"):  # collects the messages for docs/errors.md
        with open(os.environ["DMT_ERRORS_LOG"], "a") as log:
            log.write(json.dumps([command, code, message[-1].replace(str(tmp_path), "OUT")]) + "\n")
    assert len([m for m in message if m.startswith("Error")]) == 1, result.output
    # Inputs are checked before any output path is created: not even an empty folder remains.
    leftovers = sorted(p.name for p in tmp_path.iterdir())
    assert leftovers == [], f"left behind: {leftovers}"


def test_every_case_is_documented() -> None:
    documented = (REPO / "docs" / "errors.md").read_text()
    missing = [case[0] for case in CASES if f"`{case[0]}`" not in documented]
    assert not missing, f"add to docs/errors.md: {missing}"


def test_debug_shows_the_traceback(files) -> None:
    result = CliRunner().invoke(
        cli, ["--debug", "export", files["newer_dmt"], "-o", "x.svg", "--exporter", "svg"]
    )
    assert result.exit_code != 0 and result.exception is not None
    assert not isinstance(result.exception, SystemExit)


def test_a_full_disk_leaves_no_partial_file(files, tmp_path: Path, monkeypatch) -> None:
    """The SVG writer hits ENOSPC half way: one-line error, no file, no temporary left."""
    import errno

    real = Path.write_bytes

    def full(self: Path, data: bytes, *args: object, **kwargs: object) -> int:
        real(self, data[: len(data) // 2], *args, **kwargs)
        raise OSError(errno.ENOSPC, "No space left on device", str(self))

    monkeypatch.setattr(Path, "write_bytes", full)
    target = tmp_path / "a.svg"
    result = CliRunner().invoke(
        cli, ["export", files["good_dmt"], "--exporter", "svg", "-o", str(target)]
    )
    assert result.exit_code == 1, result.output
    assert "No space left on device" in result.output and "Traceback" not in result.output
    assert list(tmp_path.iterdir()) == []


def test_newer_format_is_refused_in_python_too(files) -> None:
    from dmt_core.errors import FormatError

    with pytest.raises(FormatError, match="upgrade"):
        SketchAnimation.load(files["newer_dmt"])

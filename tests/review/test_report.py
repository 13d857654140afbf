"""The before/after report (JSON, PNGs, one self-contained HTML page opened in headless Chromium) and the pictures
(`warpclean render`: filmstrip PNG, GIF, MP4)."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from warpclean.analysis.artifacts import analyze
from warpclean.analysis.report import SUMMARY_KEYS
from warpclean.cli import main
from warpclean.demos.step_reach import DemoConfig, make_demo_clip
from warpclean.errors import InputError
from warpclean.io.usd_clip import save_clip
from warpclean.review.render import _ffmpeg, render_clip
from warpclean.review.report import REPORT_FILES, differences, write_report

CHROMIUM = Path("/usr/bin/chromium")
PLOTS = ("root_height.png", "penetration.png", "feet.png")


def demo_pair(seconds: float = 3.0):
    raw = make_demo_clip(DemoConfig(seconds=seconds))
    refined = make_demo_clip(DemoConfig(seconds=seconds, float_height=0.0, slide_distance=0.0, arm_into_chest=False))
    refined.name = "demo_refined"
    return raw, refined


def two_characters(clip):
    out = clip.copy()
    other = out.characters[0].copy()
    other.name = "Partner"
    other.root_pos_w = other.root_pos_w + [0.0, 0.5, 0.0]  # close enough for the arms to touch
    out.characters.append(other)
    return out.validate()


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    raw, refined = demo_pair()
    out = tmp_path_factory.mktemp("report") / "report"
    return write_report(raw, refined, out, device="cpu"), raw, refined


@pytest.mark.slow
def test_report_files_and_json(report_dir):
    rep, raw, refined = report_dir
    for name in REPORT_FILES:
        assert (rep.out_dir / name).is_file(), name
    for name in (*PLOTS, "filmstrip.png"):
        with Image.open(rep.out_dir / name) as im:
            assert im.format == "PNG" and im.size[0] > 400 and im.size[1] > 150
            assert np.asarray(im.convert("L")).std() > 5  # not blank
    with Image.open(rep.out_dir / "preview.gif") as im:
        assert im.format == "GIF" and im.n_frames >= 10
    data = json.loads((rep.out_dir / "report.json").read_text())
    assert data["raw"] == json.loads(json.dumps(analyze(raw, "cpu").to_json()))
    assert data["refined"]["summary"] == json.loads(json.dumps(analyze(refined, "cpu").to_json()["summary"]))
    assert set(data["differences"]) == set(SUMMARY_KEYS) and set(data["files"]) == set(REPORT_FILES)
    d = data["differences"]
    # the demo's artifacts are gone in the "refined" clip: -100 %
    assert d["self_penetration_max_m"]["raw"] > 0.03 and d["self_penetration_max_m"]["change_pct"] == -100.0
    assert d["floating_mm"]["raw"] > 1.0 and d["floating_mm"]["change_pct"] == -100.0
    assert d["inter_penetration_max_m"] == {"raw": None, "refined": None, "change": None, "change_pct": None}
    h = d["root_height_max_m"]
    assert h["change"] == pytest.approx(h["refined"] - h["raw"], abs=1e-8)
    assert h["change_pct"] == pytest.approx(100 * h["change"] / h["raw"], abs=1e-3)


def test_report_compares_the_ball(tmp_path):
    """A kick whose refined ball flies 0.4 m further: the props section of report.json and report.html."""
    from warpclean.demos.kick import make_kick_clip

    raw = make_kick_clip()
    refined = raw.copy()
    refined.name = "kick_refined"
    ball = refined.props[0]
    launch = raw.meta["kick"]["launch_frame"]
    ball.pos_w = ball.pos_w + np.where(np.arange(ball.frames)[:, None] > launch,
                                       np.linspace(0.0, 0.4, ball.frames)[:, None] * [1.0, 0.0, 0.0], 0.0)
    rep = write_report(raw, refined, tmp_path / "r", device="cpu", pictures=False)
    (row,) = json.loads((rep.out_dir / "report.json").read_text())["props"]
    assert row["name"] == "Ball" and row["reference_launch_frame"] == launch
    # the shift grows by 0.4 / (frames - 1) a frame; at the touchdown, a fraction of a frame before the landing frame
    land, touchdown, rec = raw.meta["kick"]["landing_frame"], raw.meta["kick"]["landing_point_m"], raw.props[0].pos_w
    frac = np.linalg.norm((touchdown - rec[land - 1])[:2]) / np.linalg.norm((rec[land - 1] - rec[land - 2])[:2])
    assert 0.0 < frac < 1.0
    assert row["landing_error_m"] == pytest.approx(0.4 * (land - 1 + frac) / (ball.frames - 1), abs=1e-4)
    assert row["foot_contact_offset_frames"] is None  # the phantom contact is still phantom
    page = (rep.out_dir / "report.html").read_text()
    assert 'id="props"' in page and "landing point cm" in page


def test_differences_of_zero_and_missing():
    d = differences({"floating_mm": 0.0, "foot_skate_m_s": None}, {"floating_mm": 2.0, "foot_skate_m_s": 0.1})
    assert d["floating_mm"] == {"raw": 0.0, "refined": 2.0, "change": 2.0, "change_pct": None}
    assert d["foot_skate_m_s"]["change"] is None


@pytest.mark.slow
@pytest.mark.skipif(not CHROMIUM.exists(), reason="/usr/bin/chromium is missing (apt-get install -y chromium; "
                                                  ".ci/run installs it)")
def test_html_opens_in_headless_chromium(report_dir, tmp_path):
    rep = report_dir[0]
    page = rep.out_dir / "report.html"
    text = page.read_text()
    assert not re.search(r'(src|href)="(?!data:)', text)  # self-contained: nothing fetched
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}"]
    proc = subprocess.run(cmd + ["--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120)
    dom = proc.stdout
    assert proc.returncode == 0 and "<table" in dom, proc.stderr[-2000:]
    images = re.findall(r"<img [^>]*src=\"data:image/(png|gif);base64,", dom)
    assert sorted(images) == ["gif", "png", "png", "png", "png"]
    # every embedded image decoded in the browser (the page counts them once loaded)
    assert re.search(r'<body[^>]*data-images-loaded="5"', dom), re.search(r"<body[^>]*>", dom)
    table = re.search(r'<table id="before-after">(.*?)</table>', dom, re.S).group(1)
    rows = re.findall(r"<tr>(.*?)</tr>", table, re.S)
    assert len(rows) == 1 + len(SUMMARY_KEYS)
    assert "floating" in table and "-100.0%" in table
    shot = tmp_path / "page.png"
    subprocess.run(cmd + [f"--screenshot={shot}", "--window-size=1200,1600", page.as_uri()], capture_output=True,
                   timeout=120)
    with Image.open(shot) as im:
        assert im.size == (1200, 1600) and np.asarray(im.convert("L")).std() > 10


@pytest.mark.slow
def test_plots_for_one_and_two_characters(tmp_path):
    raw, refined = demo_pair(2.0)
    one = write_report(raw, refined, tmp_path / "one", device="cpu", pictures=False)
    two = write_report(two_characters(raw), two_characters(refined), tmp_path / "two", device="cpu", pictures=False)
    for rep in (one, two):
        for name in PLOTS:
            assert (rep.out_dir / name).is_file()
        assert not (rep.out_dir / "preview.gif").exists()
    with Image.open(one.out_dir / "feet.png") as a, Image.open(two.out_dir / "feet.png") as b:
        assert b.size[1] > 1.8 * a.size[1]  # a row per foot: four feet
    data = json.loads((two.out_dir / "report.json").read_text())
    assert data["raw"]["characters"] == ["Performer", "Partner"]
    assert data["differences"]["inter_penetration_max_m"]["raw"] is not None
    assert json.loads((one.out_dir / "report.json").read_text())["differences"]["inter_penetration_max_m"][
        "raw"] is None


def test_report_refuses_existing_files_and_unpaired_clips(tmp_path):
    raw, refined = demo_pair(1.5)
    out = tmp_path / "rep"
    out.mkdir()
    (out / "feet.png").write_text("keep")
    with pytest.raises(InputError, match="exists"):
        write_report(raw, refined, out, device="cpu")
    assert (out / "feet.png").read_text() == "keep" and len(list(out.iterdir())) == 1
    other = make_demo_clip(DemoConfig(seconds=1.0))
    with pytest.raises(InputError, match="frames"):
        write_report(raw, other, tmp_path / "rep2", device="cpu")
    assert not (tmp_path / "rep2").exists()


@pytest.mark.slow
def test_cli_report_and_render(tmp_path, capsys):
    raw, refined = demo_pair(1.5)
    raw_p, ref_p = save_clip(raw, tmp_path / "raw.usda"), save_clip(refined, tmp_path / "refined.usda")
    out = tmp_path / "rep"
    assert main(["report", str(raw_p), str(ref_p), "-o", str(out), "--no-pictures", "--device", "cpu"]) == 0
    text = capsys.readouterr().out
    assert "floating" in text and "-100.0%" in text and (out / "report.html").is_file()
    assert main(["report", str(raw_p), str(ref_p), "-o", str(out), "--no-pictures"]) == 2
    assert "exists" in capsys.readouterr().err
    png, gif = tmp_path / "strip.png", tmp_path / "clip.gif"
    assert main(["render", str(raw_p), "-o", str(png), "--frames", "4"]) == 0
    assert main(["render", str(raw_p), "-o", str(gif)]) == 0
    with Image.open(png) as im:
        assert im.size[0] > 3 * im.size[1]  # four panels in a row
    with Image.open(gif) as im:
        assert im.n_frames >= 10
    assert main(["render", str(raw_p), "-o", str(tmp_path / "clip.tiff")]) == 2
    assert "must end in" in capsys.readouterr().err


def test_render_mp4(tmp_path):
    clip = make_demo_clip(DemoConfig(seconds=1.0))
    out = tmp_path / "clip.mp4"
    if _ffmpeg() is None:
        with pytest.raises(InputError, match="ffmpeg"):
            render_clip(clip, out, device="cpu")
        assert not out.exists()
        pytest.skip("no ffmpeg (pip install imageio-ffmpeg): checked the refusal only")
    render_clip(clip, out, device="cpu")
    assert out.stat().st_size > 1000 and out.read_bytes()[4:8] == b"ftyp"  # an MP4 container

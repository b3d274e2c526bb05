"""The localize / experiments / replay / demo commands end to end (small, seeded)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from deeplocnet.cli import main


@pytest.fixture(scope="module")
def office(shared_data: Path) -> list[str]:
    d = shared_data / "layouts"
    return ["--layout", str(d / "TA-Office.lay"), "--ini", str(d / "TA-Office.ini")]


def test_localize_json_schema(office: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["localize", *office, "--algo", "fastslam", "--mode", "sc", "--dim", "2", "--trials", "2",
               "--seed", "5", "--particles", "200", "--model", "ratio-rule", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["rmse_m"]) == {"mean", "median", "std", "per_trial"}
    assert len(out["rmse_m"]["per_trial"]) == 2
    assert out["rmse_m"]["mean"] < 1.3 * 1.859    # measured 1.859 m on these two seeded walks
    assert out["crlb_m"] > 0 and out["rmse_over_crlb"] > 0
    assert set(out["ap_error_m"]) == {"prior", "final"}
    cfg = out["config"]
    for key in ("preset", "algo", "mode", "dim", "n_particles", "step_m", "motion_std_max_m",
                "measurement_std_range_m", "sensing_range_m", "ap_noise_max_m", "known_start",
                "scan_every", "seed", "trials", "classifier", "layout", "ini", "crlb_sigma_db"):
        assert key in cfg, key
    assert cfg["n_particles"] == 200 and cfg["preset"] == "paper" and cfg["seed"] == 5
    assert out["paper_rmse_m"] == pytest.approx(1.8169)


def test_localize_pf_has_no_ap_error_and_plots(office: list[str], tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "t.png"
    rc = main(["localize", *office, "--algo", "pf", "--mode", "nc", "--trials", "1", "--particles", "100",
               "--preset", "realistic", "--json", "--plot", str(png)])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert "ap_error_m" not in out and out["config"]["known_start"] is False
    assert png.stat().st_size > 10_000


def test_user_errors_are_one_line(office: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["localize", "--layout", "/nonexistent.lay", "--ini", "/nonexistent.ini", "--trials", "1",
               "--mode", "nc"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "nonexistent" in err
    rc = main(["localize", *office, "--mode", "sc", "--model", "/no/such/lut.npz", "--trials", "1"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1


def test_experiments_writes_table_and_plots(office: list[str], tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["experiments", *office, "--trials", "2", "--particles", "150", "--dim", "2,3",
               "--modes", "nc,sc", "--jobs", "2", "--model", "ratio-rule", "--out", str(tmp_path)])
    assert rc == 0
    table = (tmp_path / "table2.md").read_text()
    assert "| 3D FS-SC |" in table and "3.32" in table       # the paper's number beside ours
    data = json.loads((tmp_path / "table2.json").read_text())
    assert len(data["cells"]) == 8
    # and ours, as computed (issue 18: only the paper's were checked): each row's bold mean is
    # the JSON's, within 1.3x of what these seeds gave (2D PF/FS nc, sc; then 3D)
    measured = {"2D PF-NC": 3.25, "2D PF-SC": 0.95, "2D FS-NC": 1.19, "2D FS-SC": 0.86,
                "3D PF-NC": 1.51, "3D PF-SC": 0.93, "3D FS-NC": 1.14, "3D FS-SC": 0.81}
    for cell, want in measured.items():
        row = re.search(rf"\| {cell} \| \*\*([0-9.]+)\*\*", table)
        assert row is not None, cell
        assert float(row.group(1)) == pytest.approx(data["cells"][cell]["rmse_m"]["mean"], abs=0.006)
        assert float(row.group(1)) <= 1.3 * want, (cell, row.group(1))
    for name in ("box_2d", "box_3d", "errors_2d", "errors_3d", "traj_2d", "traj_3d", "traj_3d_top"):
        assert (tmp_path / f"{name}.png").stat().st_size > 5_000, name
    assert "2D PF-SC" in capsys.readouterr().out


def test_experiments_out_defaults_to_a_new_folder_here(office: list[str], tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "docs" / "results").mkdir(parents=True)
    for _ in range(2):  # a second run in the same second gets its own folder too
        assert main(["experiments", *office, "--trials", "1", "--particles", "50", "--dim", "2",
                     "--modes", "nc", "--jobs", "1", "--no-plots"]) == 0
    made = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("experiments-"))
    assert len(made) == 2 and all((tmp_path / m / "table2.json").is_file() for m in made)
    assert not any((tmp_path / "docs" / "results").iterdir())
    capsys.readouterr()


def test_replay_cli(shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = shared_data / "name-building"
    t = d / "trial1"
    rc = main(["replay", "--aps", str(d / "aps.csv"), "--wifi", str(t / "wifi.csv"),
               "--odom", str(t / "odom.csv"), "--ground-truth", str(t / "ground_truth.csv"),
               "--algo", "pf", "--mode", "nc", "--particles", "500", "--seed", "1", "--json",
               "--plot", str(tmp_path / "r.png")])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["trajectory"]) == 48 and all(len(p) == 2 for p in out["trajectory"])
    assert out["ate_m"] > 0 and out["odometry_ate_m"] > 0
    assert (tmp_path / "r.png").is_file()


def test_demo_small(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "demo.png"
    rc = main(["demo", "--trials", "2", "--particles", "150", "--jobs", "1", "--model", "ratio-rule",
               "--out", str(png)])
    assert rc == 0
    text = capsys.readouterr().out
    for row in ("PF-NC", "PF-HC", "PF-SC", "FS-NC", "FS-HC", "FS-SC"):
        assert f"| {row} |" in text
    assert "1.59" in text and "6.92" in text                  # paper's numbers beside ours
    # and ours (issue 18: only the paper's were checked): measured with these seeds, 1.3x allowed
    measured = {"PF-NC": 3.25, "PF-HC": 0.09, "PF-SC": 0.95, "FS-NC": 1.19, "FS-HC": 0.09, "FS-SC": 0.86}
    for row, want in measured.items():
        got = re.search(rf"\| {row} \| ([0-9.]+) \|", text)
        assert got is not None and float(got.group(1)) <= 1.3 * want + 0.005, (row, got)
    assert png.stat().st_size > 10_000


def test_demo_without_a_classifier_runs_nc_and_fails_one_line(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["demo", "--trials", "1", "--particles", "100", "--jobs", "1", "--model",
               str(tmp_path / "missing_lut.npz"), "--out", str(tmp_path / "d.png")])
    out, err = capsys.readouterr()
    assert rc == 1
    assert "| PF-NC |" in out and "| FS-NC |" in out and "| PF-SC |" not in out
    lines = [ln for ln in err.strip().splitlines() if "error" in ln]
    assert len(lines) == 1 and "hc/sc not run" in lines[0]


def test_experiments_caption_names_hc_nlos(office: list[str], tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    for preset, said in (("realistic", "hc's NLOS calls on the NLOS branch (hc_nlos branch)"),
                         ("realistic-hcdrop", "hc's NLOS calls dropped (hc_nlos drop)")):
        out = tmp_path / preset
        assert main(["experiments", *office, "--trials", "1", "--particles", "60", "--dim", "2",
                     "--modes", "hc", "--preset", preset, "--jobs", "1", "--no-plots",
                     "--out", str(out)]) == 0
        assert said in (out / "table2.md").read_text()
    capsys.readouterr()

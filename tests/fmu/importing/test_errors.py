"""Every FMU error is clear: it names the file, the variable, the platform, the time, the FMU's log."""

from __future__ import annotations

import os
import re
import shutil
import stat
import zipfile
from pathlib import Path

import pytest

import cosim
from cosim.cli import main
from fmu.importing.archive import ExtractedFmu, FmuError, ZippedFmu
from fmu.importing.interface import describe, read_interface


def _diagram(fmu_diagram, fmu_line: str, extra: str = "") -> str:
    return fmu_diagram(f"""
diagram: errors
blocks:
  plant: {{type: fmu, {fmu_line}}}
{extra}simulation: {{t_end: 1.0, step: 0.01}}
""")


def _rewrite(src: Path, dst: Path, rename=None, replace=None) -> Path:
    """Copy an FMU archive, renaming members or replacing a member's text."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            name = rename(info.filename) if rename else info.filename
            if replace and info.filename in replace:
                data = replace[info.filename](data.decode()).encode()
            zout.writestr(name, data)
    return dst


def _check_fails(path: str, capsys, line_fragment: str, message: str) -> str:
    assert main(["check", path]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and message in err, err
    assert re.match(rf"^{re.escape(path)}:\d+:\d+: error: ", err), err
    assert line_fragment in err
    return err


def test_missing_file(fmu_diagram, capsys):
    path = _diagram(fmu_diagram, "path: nowhere/plant.fmu")
    err = _check_fails(path, capsys, "block 'plant' (fmu)", "no FMU file")
    assert "nowhere/plant.fmu (relative to the diagram's folder)" in err


def test_not_a_zip(tmp_path, fmu_diagram, capsys):
    fake = tmp_path / "fake.fmu"
    fake.write_text("not an archive")
    _check_fails(_diagram(fmu_diagram, f"path: {fake}"), capsys, "fake.fmu", "not an FMU (an FMU is a ZIP archive)")


def test_no_binary_for_this_platform_lists_the_platforms_it_has(fmus, tmp_path, fmu_diagram, capsys):
    windows_only = _rewrite(fmus["msd"], tmp_path / "win.fmu",
                            rename=lambda n: n.replace("binaries/linux64/", "binaries/win64/").replace(".so", ".dll"))
    err = _check_fails(_diagram(fmu_diagram, f"path: {windows_only}"), capsys, "win.fmu",
                       "no binary for this platform (linux64)")
    assert "the FMU has: win64" in err


def test_unsupported_fmi_version(fmus, tmp_path, fmu_diagram, capsys):
    old = _rewrite(fmus["msd"], tmp_path / "old.fmu",
                   replace={"modelDescription.xml": lambda t: t.replace('fmiVersion="2.0"', 'fmiVersion="1.0"')})
    _check_fails(_diagram(fmu_diagram, f"path: {old}"), capsys, "old.fmu",
                 "FMI 1.0 is not supported (FMI 2.0 and 3.0 are)")


def test_a_variable_that_does_not_exist_gets_the_closest_names(fmus, fmu_diagram, capsys):
    path = _diagram(fmu_diagram, f"path: {fmus['msd']}, params: {{stiffnes: 3.0, kk: 1}}")
    err = _check_fails(path, capsys, "the FMU has no variable 'stiffnes'", "no variable")
    path = _diagram(fmu_diagram, f"path: {fmus['msd']}, params: {{x00: 3.0}}")
    err = _check_fails(path, capsys, "'x00'", "no variable")
    assert "did you mean: x0" in err


@pytest.mark.parametrize("name, why", [("omega", "calculated parameter"), ("position", "causality 'output'")])
def test_setting_what_cannot_be_set_names_the_variable_and_why(fmus, fmu_diagram, capsys, name, why):
    path = _diagram(fmu_diagram, f"path: {fmus['msd']}, params: {{{name}: 3.0}}")
    _check_fails(path, capsys, f"cannot set '{name}'", why)


def test_setting_a_constant_is_refused(fmus, fmu_diagram, capsys):
    path = _diagram(fmu_diagram, f"path: {fmus['ticker']}, params: {{two: 3.0}}")
    _check_fails(path, capsys, "cannot set 'two'", "is a constant")


def test_start_values_are_typed_by_the_model_description(fmus, fmu_diagram, capsys):
    _check_fails(_diagram(fmu_diagram, f"path: {fmus['ticker']}, params: {{start_count: 1.5}}"), capsys,
                 "'start_count' is Integer", "expected an integer")
    _check_fails(_diagram(fmu_diagram, f"path: {fmus['ticker']}, params: {{verbose: 1}}"), capsys,
                 "'verbose' is Boolean", "expected true or false")
    _check_fails(_diagram(fmu_diagram, f"path: {fmus['msd']}, params: {{k: stiff}}"), capsys,
                 "'k' is Real", "expected a number")


@pytest.fixture
def bounded_ball(fmus, tmp_path):
    """The bouncing ball with e declared min="0.5" max="1" (as the Reference FMU declares it)."""
    def bounded(text: str) -> str:
        return text.replace('<Real start="0.7"', '<Real min="0.5" max="1" start="0.7"', 1)

    return _rewrite(Path(fmus["ball"]), tmp_path / "BoundedBall.fmu", replace={"modelDescription.xml": bounded})


@pytest.mark.parametrize(("value", "words"), [
    (0.3, "'e' = 0.3 is below its minimum 0.5 (the FMU's min)"),
    (1.2, "'e' = 1.2 is above its maximum 1 (the FMU's max)"),
    (0.5, None), (1.0, None), (0.7, None),
])
def test_an_fmus_min_and_max_bound_its_params_and_set_values(bounded_ball, fmu_diagram, capsys, value, words):
    path = _diagram(fmu_diagram, f"path: {bounded_ball}, params: {{e: {value}}}")
    if words is None:
        assert main(["check", path]) == 0
        return
    _check_fails(path, capsys, "block 'plant' (fmu)", words)
    plain = _diagram(fmu_diagram, f"path: {bounded_ball}")
    assert main(["check", plain, "--set", f"plant.e={value}"]) == 2
    assert words in capsys.readouterr().err


def test_a_missing_interface_is_named(fmus, fmu_diagram, capsys):
    from fmu.exporting.build import build_fmu
    from tests.fmu.models import LAG_WITH_FEEDTHROUGH

    cs_only = build_fmu(LAG_WITH_FEEDTHROUGH, Path(fmus["lag"]).parent / "LagCS.fmu", interfaces=("cs",))
    _check_fails(_diagram(fmu_diagram, f"path: {cs_only}, interface: me"), capsys, "LagCS.fmu",
                 "the FMU has no me interface (it offers: cs)")


@pytest.mark.parametrize("interface", ["cs", "me"])
def test_an_fmu_failing_during_the_run_reports_time_and_its_log(fmus, fmu_diagram, interface):
    path = _diagram(fmu_diagram, f"path: {fmus['failing']}, interface: {interface}, params: {{fail_time: 0.5}}")
    result = cosim.run(path)
    assert result.status == "failed"
    assert "block 'plant'" in result.message and "t = 0.5" in result.message
    assert "FMU log: [ERROR] plant: internal solver diverged at t = 0.5" in result.message
    assert result.time[-1] == pytest.approx(0.49)  # the step from 0.49 s to 0.5 s failed


def _zip_with(path: Path, name: str, data: bytes = b"x", mode: int | None = None) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
        info = zipfile.ZipInfo(name)
        if mode is not None:
            info.external_attr = mode << 16
        z.writestr(info, data)
    return path


@pytest.mark.parametrize("kind", [ExtractedFmu, ZippedFmu])
@pytest.mark.parametrize("member", ["../escape.txt", "binaries/../../escape.txt", "/etc/escape.txt"])
def test_extraction_refuses_paths_that_leave_the_folder(tmp_path, member, kind):
    evil = _zip_with(tmp_path / "evil.fmu", member)
    with pytest.raises(FmuError, match="leaves the FMU's folder"):
        kind(evil)
    assert not (tmp_path.parent / "escape.txt").exists()


@pytest.mark.parametrize("kind", [ExtractedFmu, ZippedFmu])
def test_extraction_refuses_symbolic_links(tmp_path, kind):
    evil = _zip_with(tmp_path / "link.fmu", "resources/passwd", b"/etc/passwd", mode=stat.S_IFLNK | 0o777)
    with pytest.raises(FmuError, match="symbolic links"):
        kind(evil)


@pytest.mark.parametrize("kind", [ExtractedFmu, ZippedFmu])
def test_an_archive_without_a_model_description_or_a_damaged_one_is_named(tmp_path, kind):
    bare = tmp_path / "bare.fmu"
    with zipfile.ZipFile(bare, "w") as z:
        z.writestr("binaries/linux64/x.so", b"")
    with pytest.raises(FmuError, match="bare.fmu: not an FMU: no modelDescription.xml"):
        kind(bare)
    broken = tmp_path / "broken.fmu"
    broken.write_bytes(b"PK\x03\x04" + b"\x00" * 40)
    with pytest.raises(FmuError, match="broken.fmu: (damaged ZIP archive|not an FMU)"):
        kind(broken)


@pytest.mark.parametrize("name", ["msd", "ball", "ticker", "msd3", "ball3", "array3"])
def test_an_fmu_read_in_place_has_the_interface_of_the_extracted_one(fmus, name):
    extracted = ExtractedFmu(fmus[name])
    try:
        in_place = ZippedFmu(fmus[name])
        assert in_place.platforms() == extracted.platforms()
        ours, theirs = read_interface(in_place), read_interface(extracted)
        assert describe(ours) == describe(theirs)  # ports, units, feedthrough, parameters, experiment
        assert [(p.name, p.size) for p in ours.inputs + ours.outputs] == \
               [(p.name, p.size) for p in theirs.inputs + theirs.outputs]
    finally:
        extracted.close()


def test_failed_extractions_leave_no_temporary_folder(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with pytest.raises(FmuError):
        ExtractedFmu(_zip_with(tmp_path / "evil.fmu", "../x"))
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("cosim-fmu-")]
    shutil.rmtree(tmp_path, ignore_errors=True)
    os.makedirs(tmp_path, exist_ok=True)

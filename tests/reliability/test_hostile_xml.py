"""Hostile XML: entity expansion ("billion laughs") and external entities (XXE) in a URDF are
refused quickly, without a memory blow-up and without reading any file outside the model,
by every path that reads a URDF (the sidecar, build_models, flexible_urdf, the CLI).

TOML has no entities: a sidecar can only carry such text as a string, which is then just a
wrong name.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import reliability_campaign as rc

from flexmm.errors import ModelError, SpecError
from flexmm.model import urdf_check
from flexmm.model.spec import parse_spec
from flexmm.model.urdf_check import check_urdf

CORPUS = Path(__file__).parent / "corpus"
HOSTILE = (
    "billion_laughs.urdf",
    "utf16_laughs.urdf",
    "xxe.urdf",
    "xxe_parameter.urdf",
    "external_dtd.urdf",
    "xinclude.urdf",
)
SECRET = "flexmm-secret-token-7f3a9c"


def _laughs(depth: int = 30, width: int = 10) -> str:
    """10**30 'lol's if expanded: no machine survives the expansion."""
    entities = ['<!ENTITY l0 "lol">'] + [
        f'<!ENTITY l{i} "{("&l" + str(i - 1) + ";") * width}">' for i in range(1, depth + 1)
    ]
    return (
        '<?xml version="1.0"?>\n<!DOCTYPE robot [\n'
        + "\n".join(entities)
        + f'\n]>\n<robot name="&l{depth};"><link name="vehicle"/></robot>\n'
    )


def _xxe(secret_file: Path) -> str:
    return (
        '<?xml version="1.0"?>\n'
        f'<!DOCTYPE robot [<!ENTITY s SYSTEM "{secret_file.as_uri()}">]>\n'
        '<robot name="&s;"><link name="&s;"><inertial><mass value="1"/>'
        '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>\n'
    )


@pytest.fixture()
def hostile_files(tmp_path):
    """The corpus's hostile files plus a 10**30 expansion and an XXE aimed at a secret."""
    secret = tmp_path / "secret.txt"
    secret.write_text(SECRET)
    files = [CORPUS / name for name in HOSTILE]
    (tmp_path / "laughs30.urdf").write_text(_laughs())
    (tmp_path / "xxe_secret.urdf").write_text(_xxe(secret))
    (tmp_path / "laughs30_utf16.urdf").write_bytes(
        _laughs().replace('version="1.0"', 'version="1.0" encoding="UTF-16"').encode("utf-16")
    )
    made = ("laughs30.urdf", "xxe_secret.urdf", "laughs30_utf16.urdf")
    return [*files, *(tmp_path / name for name in made)]


def test_hostile_urdfs_are_refused_within_a_second_without_leaking(hostile_files):
    for path in hostile_files:
        start = time.perf_counter()
        with pytest.raises(ModelError) as info:
            check_urdf(path)
        assert time.perf_counter() - start < 1.0, path
        text = str(info.value)
        assert text.startswith(str(path))
        assert "DOCTYPE" in text or "XInclude" in text, text
        assert SECRET not in text and "root:" not in text


def test_the_parser_itself_refuses_and_expands_nothing_without_the_byte_scan(
    hostile_files, monkeypatch
):
    """Defence in depth: with the raw DOCTYPE/ENTITY scan switched off, lxml (entities not
    resolved, no network, no DTD) still neither expands nor reads, and the DOCTYPE is refused
    from the parsed document."""
    monkeypatch.setattr(urdf_check, "_FORBIDDEN_MARKUP", ())
    for path in hostile_files:
        start = time.perf_counter()
        with pytest.raises(ModelError) as info:
            check_urdf(path)
        assert time.perf_counter() - start < 1.0, path
        assert SECRET not in str(info.value)


def test_a_sidecar_pointing_at_a_hostile_urdf_is_refused(hostile_files):
    for path in hostile_files:
        data = copy.deepcopy(rc.BASE_SPEC)
        data["model"]["urdf"] = str(path)
        with pytest.raises(ModelError, match=r"DOCTYPE|XInclude"):
            parse_spec(data, rc.SPEC_PATH)


def test_toml_carries_entities_only_as_plain_strings():
    data = copy.deepcopy(rc.BASE_SPEC)
    data["model"]["tip_link"] = "&lol9;"
    with pytest.raises(SpecError, match=r"a link of paper_arm\.urdf"):
        parse_spec(data, rc.SPEC_PATH)


_MEMORY_PROBE = textwrap.dedent(
    """
    import contextlib, copy, dataclasses, io, json, resource, sys, time
    import flexmm
    from flexmm.cli import main
    from flexmm.errors import ModelError
    from flexmm.model.flexible_urdf import flexible_urdf
    from flexmm.model.robot import build_models
    import yourdfpy  # the readers' library (flexmm imports it on first use): before the cap

    spec = flexmm.load_spec(flexmm.paper_spec_path())
    # cap the address space 256 MB above what the imports took: an expansion would fail
    with open("/proc/self/status") as status:
        size = next(int(l.split()[1]) for l in status if l.startswith("VmSize")) * 1024
    resource.setrlimit(resource.RLIMIT_AS, (size + 256 * 2**20, resource.RLIM_INFINITY))
    report = []
    for name in sys.argv[1:]:
        start = time.perf_counter()
        spec_h = dataclasses.replace(spec, model=dataclasses.replace(spec.model, urdf=name))
        outcomes = []
        for read in (lambda: build_models(spec_h), lambda: flexible_urdf(name, ("link1",), "x")):
            try:
                read()
                outcomes.append("loaded")
            except ModelError as exc:
                outcomes.append(str(exc))
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            code = main(["run", "S1", "--quiet", "--model", name, "--out", "/nonexistent"])
        outcomes.append([code, err.getvalue()])
        report.append([name, time.perf_counter() - start, outcomes])
    print(json.dumps(report))
    """
)


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="Linux /proc")
def test_every_reader_refuses_hostile_urdfs_under_a_memory_cap(hostile_files):
    proc = subprocess.run(
        [sys.executable, "-c", _MEMORY_PROBE, *map(str, hostile_files)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    for name, seconds, (built, edited, (code, stderr)) in json.loads(proc.stdout):
        assert seconds < 3.0, name  # three readers in well under a second each
        for message in (built, edited, stderr):
            assert "DOCTYPE" in message or "XInclude" in message, (name, message)
            assert SECRET not in message
        assert code == 2, (name, stderr)
        assert "Traceback" not in stderr

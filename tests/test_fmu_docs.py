"""The documentation inside every FMU (documentation/index.html, its plot, model.png), FMI 2 and FMI 3
(``fmus/fmi3/``, whose page lists the FMI 3 variables): generated from the same declarations as the
model description, checked against it, reproducible, and covered by the freshness check."""

from __future__ import annotations

import shutil
import zipfile
from html.parser import HTMLParser
from xml.etree import ElementTree as ET

import pytest

from orchestrator.fmubuild.build import ROOT, SLAVES, fmu_path
from orchestrator.fmubuild.documentation import (
    EXTERNAL_DEPENDENCIES,
    ICON,
    INDEX,
    PLOT,
    documentation_files,
    png_comment,
)
from orchestrator.fmubuild.freshness import stale_files

pytestmark = pytest.mark.fmu

#: Every FMU of the bundle, FMI 2 and FMI 3: (slave, FMI version), with its id.
BOTH = [(s, fmi) for fmi in (2, 3) for s in SLAVES]
BOTH_IDS = [f"{s.model}-fmi{fmi}" for s, fmi in BOTH]


def _fmu(slave, fmi: int = 2):
    return fmu_path(slave.model) if fmi == 2 else fmu_path(slave.model).parent / "fmi3" / f"{slave.model}.fmu"


class _Table(HTMLParser):
    """The rows of the page's variable table, as lists of cell texts."""

    def __init__(self):
        super().__init__()
        self.rows: list[list[str]] = []
        self._in_table = self._cell = False

    def handle_starttag(self, tag, attrs):
        if tag == "table" and ("class", "variables") in attrs:
            self._in_table = True
        elif self._in_table and tag == "tr":
            self.rows.append([])
        elif self._in_table and tag in ("td", "th"):
            self._cell = True
            self.rows[-1].append("")

    def handle_endtag(self, tag):
        if tag == "table":
            self._in_table = False
        elif tag in ("td", "th"):
            self._cell = False

    def handle_data(self, data):
        if self._in_table and self._cell:
            self.rows[-1][-1] += data


def _read(fmu, name):
    with zipfile.ZipFile(fmu) as z:
        return z.read(name)


def _rows(fmu) -> tuple[dict[str, int], list[list[str]]]:
    parser = _Table()
    parser.feed(_read(fmu, INDEX).decode("utf-8"))
    head, *rows = parser.rows
    return {name: i for i, name in enumerate(head)}, rows


@pytest.mark.parametrize("slave", SLAVES, ids=[s.model for s in SLAVES])
def test_the_page_lists_every_variable_of_the_model_description_as_it_says(slave):
    fmu = fmu_path(slave.model)
    col, rows = _rows(fmu)
    assert "dimensions" not in col
    md = ET.fromstring(_read(fmu, "modelDescription.xml"))
    xml = [sv for sv in md.iter("ScalarVariable")]
    assert [r[col["name"]] for r in rows] == [sv.get("name") for sv in xml]
    for row, sv in zip(rows, xml):
        typed = next(iter(sv))
        assert row[col["value reference"]] == sv.get("valueReference")
        assert row[col["causality"]] == sv.get("causality")
        assert row[col["variability"]] == (sv.get("variability") or "")
        assert row[col["type"]] == typed.tag
        assert row[col["unit"]] == typed.get("unit", "")
        assert row[col["start"]] == typed.get("start", "")
        assert row[col["min"]].lstrip("> ") == typed.get("min", "")
        assert row[col["max"]] == typed.get("max", "")
        assert row[col["description"]] == sv.get("description", "")


@pytest.mark.parametrize("slave", SLAVES, ids=[s.model for s in SLAVES])
def test_the_fmi3_page_lists_every_fmi3_variable_with_its_type_dimensions_and_value_reference(slave):
    """The page inside ``fmus/fmi3/<Model>.fmu`` lists what its FMI 3 model description declares, in its order:
    Float64/Int32/Boolean/String, an array's length, the value references, units, starts, the bounds, and the
    independent variable ``time`` last; none of the FMI 2 names an array stands for (``k_lqr_1``)."""
    fmu = _fmu(slave, 3)
    col, rows = _rows(fmu)
    md = ET.fromstring(_read(fmu, "modelDescription.xml"))
    assert md.get("fmiVersion") == "3.0"
    variables = list(md.find("ModelVariables"))
    assert [r[col["name"]] for r in rows] == [v.get("name") for v in variables]
    for row, v in zip(rows, variables):
        start = v.find("Start").get("value") if v.tag == "String" and v.find("Start") is not None else v.get("start")
        assert row[col["type"]] == v.tag and v.tag in ("Float64", "Int32", "Boolean", "String")
        assert row[col["value reference"]] == v.get("valueReference")
        assert row[col["dimensions"]] == " × ".join(d.get("start") for d in v.findall("Dimension"))
        for key in ("causality", "variability", "initial", "unit", "max", "description"):
            assert row[col[key]] == (v.get(key) or ""), (v.get("name"), key)
        assert row[col["start"]] == (start or "")
        assert row[col["min"]].lstrip("> ") == (v.get("min") or "")
    assert rows[-1][col["name"]] == "time" and rows[-1][col["causality"]] == "independent"
    assert rows[-1][col["unit"]] == "s" and rows[-1][col["type"]] == "Float64"
    col2, rows2 = _rows(fmu_path(slave.model))
    fmi2_types = {r[col2["name"]]: r[col2["type"]] for r in rows2}
    arrays = [r for r in rows if r[col["dimensions"]]]
    for r in arrays:  # an array stands for FMI 2 scalars of other names, or for the numbers of an FMI 2 String
        assert int(r[col["dimensions"]]) == len(r[col["start"]].split())
        assert fmi2_types.get(r[col["name"]], "String") == "String"
    if slave.model == "QuarterCarPlant":
        assert {r[col["name"]]: r[col["dimensions"]] for r in arrays} == {"damper_velocity": "11",
                                                                           "damper_force": "11"}
    if slave.model == "AdaptiveSuspensionController":
        assert {"k_comf", "k_lqr", "k_safe", "k_susp"} <= {r[col["name"]] for r in arrays}
        assert "k_lqr_1" not in {r[col["name"]] for r in rows}
    page = _read(fmu, INDEX).decode("utf-8")
    assert "FMI 3.0 co-simulation FMU" in page and "<code>fixedInternalStepSize</code>" in page
    assert "fixedInternalStepSize=0.001" in page and "needsExecutionTool=false" in page
    assert "fmi3DoStep" in page and "fmi2" not in page and "win64" not in page


@pytest.mark.parametrize("slave", SLAVES, ids=[s.model for s in SLAVES])
def test_an_fmi3_fmu_says_what_the_machine_needs_in_its_external_dependencies(slave):
    """FMI 3.0 (2.5.1): an FMU that depends on external resources documents them in
    documentation/externalDependencies.{txt|html}: here a CPython 3.10 or later that the binary finds."""
    text = _read(_fmu(slave, 3), EXTERNAL_DEPENDENCIES).decode("utf-8")
    assert "CPython 3.10 or later" in text and "SUSPENSION_FMU_PYTHON" in text and "--self-contained" in text
    with zipfile.ZipFile(fmu_path(slave.model)) as z:
        assert EXTERNAL_DEPENDENCIES not in z.namelist()  # the FMI 2 FMU says it in its page


@pytest.mark.parametrize(("slave", "fmi"), BOTH, ids=BOTH_IDS)
def test_the_page_says_what_it_models_with_the_papers_numbers(slave, fmi):
    page = _read(_fmu(slave, fmi), INDEX).decode("utf-8")
    for section in ("What it models", "Variables", "Steps", "What bad input gets", "Reference run"):
        assert f">{section}</h2>" in page
    assert '<img src="reference.png"' in page
    expected = {"QuarterCarPlant": ["m_c = 94.38 kg", "c_w = 152186 N/m", "F̂_f1 = 115 N"],
                "LinearMotorActuator": ["[[-320.402, 0], [250, -250]]", "F = 100 N/A"],
                "RoadProfile": ["ĥ = 2h = 4.5 cm", "<code>dt</code> = 0.001 s"],
                "SuspensionEstimator": ["c_w = 152186 N/m", "Kalman"],
                "AdaptiveSuspensionController": ["k_comf = [-7605.45, 21.25, 789.35, 364]", "±4000 N"]}
    for text in expected[slave.model]:
        assert text in page, text
    assert "2026" not in page and "generationDateAndTime" not in page  # no build date


@pytest.mark.parametrize(("slave", "fmi"), BOTH, ids=BOTH_IDS)
def test_the_images_are_pngs_with_their_data_digest_and_no_date(slave, fmi):
    for name in (PLOT, ICON):
        data = _read(_fmu(slave, fmi), name)
        assert data.startswith(b"\x89PNG\r\n\x1a\n")
        assert (png_comment(data) or "").startswith("sha256:")
        assert b"Software" not in data and b"Creation Time" not in data and b"tIME" not in data


def test_a_second_generation_gives_the_same_bytes(tmp_path):
    slave = next(s for s in SLAVES if s.model == "LinearMotorActuator")
    first = documentation_files(slave.script, slave.model, ROOT, "0123456789")
    assert first == documentation_files(slave.script, slave.model, ROOT, "0123456789")
    assert set(first) == {INDEX, PLOT, ICON}
    assert b"sources digest <code>0123456789</code>" in first[INDEX]
    third = documentation_files(slave.script, slave.model, ROOT, "0123456789", fmi=3)
    assert set(third) == {INDEX, PLOT, ICON, EXTERNAL_DEPENDENCIES}
    assert third[PLOT] == first[PLOT] and third[ICON] == first[ICON]  # one run, one icon, for both versions
    assert third[INDEX] != first[INDEX] and b"FMI 3.0 co-simulation FMU" in third[INDEX]


def _replace(fmu, out, name, data):
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            dst.writestr(info, data if info.filename == name else src.read(info.filename))


def test_the_freshness_check_covers_the_documentation(tmp_path):
    fmu = fmu_path("RoadProfile")
    assert not [p for p in stale_files(fmu) if "documentation" in p or ICON in p]
    page = _read(fmu, INDEX).replace(b"sampled at the communication points", b"sampled now and then")
    _replace(fmu, tmp_path / "RoadProfile.fmu", INDEX, page)
    assert f"{INDEX}: differs from what the sources generate" in stale_files(tmp_path / "RoadProfile.fmu")
    other = _read(fmu_path("LinearMotorActuator"), PLOT)  # a valid plot of other data
    (tmp_path / "b").mkdir()
    _replace(fmu, tmp_path / "b" / "RoadProfile.fmu", PLOT, other)
    assert f"{PLOT}: shows other data than the sources give" in stale_files(tmp_path / "b" / "RoadProfile.fmu")


def test_the_freshness_check_compares_an_fmi3_fmus_own_page(tmp_path):
    """An FMI 3 FMU whose page is its FMI 2 twin's (the FMI 2 variables) is stale, and so is one whose external
    dependencies were edited; the committed one is not."""
    fmu = fmu_path("RoadProfile").parent / "fmi3" / "RoadProfile.fmu"
    assert not [p for p in stale_files(fmu) if "documentation" in p or ICON in p]
    _replace(fmu, tmp_path / "RoadProfile.fmu", INDEX, _read(fmu_path("RoadProfile"), INDEX))
    assert f"{INDEX}: differs from what the sources generate" in stale_files(tmp_path / "RoadProfile.fmu")
    (tmp_path / "b").mkdir()
    _replace(fmu, tmp_path / "b" / "RoadProfile.fmu", EXTERNAL_DEPENDENCIES, b"nothing needed\n")
    assert f"{EXTERNAL_DEPENDENCIES}: differs from what the sources generate" in \
        stale_files(tmp_path / "b" / "RoadProfile.fmu")


def test_a_changed_declaration_changes_the_documentation(tmp_path):
    """The page follows the slave's declarations: a new description in the source is a stale FMU."""
    for pkg in ("plant_fmu", "controller_fmu"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    road = tmp_path / "plant_fmu" / "slaves" / "road_profile.py"
    road.write_text(road.read_text().replace('"amplitude factor"', '"amplitude factor of the road"'))
    slave = next(s for s in SLAVES if s.model == "RoadProfile")
    page = documentation_files(slave.script, slave.model, tmp_path, "0")[INDEX].decode()
    assert "<td>amplitude factor of the road</td>" in page

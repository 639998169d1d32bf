"""yourdfpy as the second parser of `coop-pin check`: what it reports that urdfdom accepts."""

import numpy as np
import pinocchio as pin

from coop_pin.app.checks import check_scene
from coop_pin.app.urdf_second_parser import second_parser_findings
from coop_pin.resources import shipped_urdf, shipped_urdfs
from coop_pin.scene import paper_scene
from coop_pin.urdf_checks import captured_c_stderr

PLANAR_3R = shipped_urdf("planar_3r").read_text()
JOINT1_LIMIT = '<limit lower="-6.2832" upper="6.2832" effort="500" velocity="10"/>'


def test_the_shipped_files_have_no_finding():
    for path in shipped_urdfs():
        assert second_parser_findings(path) == [], path


def test_a_limit_without_lower_is_reported_where_urdfdom_reads_zero(tmp_path):
    path = tmp_path / "arm.urdf"
    no_lower = JOINT1_LIMIT.replace('lower="-6.2832" ', "")
    path.write_text(PLANAR_3R.replace(JOINT1_LIMIT, no_lower, 1))
    model = pin.buildModelFromUrdf(str(path))
    np.testing.assert_array_equal(model.lowerPositionLimit, [0.0, -6.2832, -6.2832])
    assert second_parser_findings(path) == [
        "URDFIncompleteError: Tag <limit> of joint is missing attribute 'lower'."
    ]
    path.write_text(PLANAR_3R.replace(JOINT1_LIMIT, no_lower))
    assert second_parser_findings(path) == [
        "URDFIncompleteError: Tag <limit> of joint is missing attribute 'lower'. (3 times)"
    ]


def test_a_file_urdfdom_reads_but_yourdfpy_cannot_load_is_reported(tmp_path):
    """An empty <geometry/>: urdfdom logs an error and drops that visual; yourdfpy fails."""
    path = tmp_path / "arm.urdf"
    path.write_text(
        PLANAR_3R.replace('<geometry><box size="0.12 0.03 0.02"/></geometry>', "<geometry/>")
    )
    with captured_c_stderr() as err:
        model = pin.buildModelFromUrdf(str(path))
    assert model.nq == 3 and "Geometry tag contains no child element" in "".join(err)
    assert second_parser_findings(path) == [
        "it cannot load the file (IndexError: list index out of range)"
    ]


def test_the_check_report_names_each_file_once():
    report = check_scene(paper_scene())
    assert "  second parser (yourdfpy) on planar_3r.urdf: no finding\n" in report
    assert "  second parser (yourdfpy) on bar.urdf: no finding\n" in report
    assert report.count("second parser (yourdfpy)") == 2

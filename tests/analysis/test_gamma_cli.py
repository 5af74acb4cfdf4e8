"""``mbd gamma`` end to end."""

import json

import pytest

from mbd.cli import main

# the worked example of docs/THEORY.md §13.8
WORKED_EXAMPLE = "(39 + 2*q1)*s^3 + 54*s^2 + (14.5 + q1)*s + 1"


def run(capsys, *argv):
    code = main(["gamma", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_json_for_the_seed(capsys):
    code, out, _ = run(capsys, "--poly", WORKED_EXAMPLE, "--param", "q1=0:1", "--json")
    data = json.loads(out)
    assert code == 0 and data["stable"] is True
    k_star = (0.5 + 744 / 52) / 0.5
    assert data["margin"] <= k_star <= data["margin_upper"] <= k_star * (1 + 1e-6)
    assert abs(data["witness"]["q1"] + 744 / 52) < 1e-6 and data["witness_root"][0] > 0
    assert data["certificate"].startswith("zero exclusion")
    assert set(data["worst"]) == {"q1"} and data["critical_frequency"] > 0


def test_unstable_family_exits_3_and_plots(capsys, tmp_path):
    for suffix in ("png", "svg"):
        path = tmp_path / f"report.{suffix}"
        code, out, _ = run(
            capsys,
            "--poly",
            "s^2 + q*s + 1",
            "--param",
            "q=0.5:2",
            "--zeta",
            "0.5",
            "--plot",
            str(path),
        )
        assert code == 3 and "NOT Gamma-stable" in out
        head = path.read_bytes()[:200]
        assert (
            head.startswith(b"\x89PNG") if suffix == "png" else b"<svg" in head or b"<?xml" in head
        )


def test_degree_drop_is_a_verdict_with_its_witness(capsys):
    # q s^2 + s + 1 on q in [-1, 1]: at q = 0 the degree drops (a root at infinity), and
    # for q < 0 the roots' product 1/q is negative: not Gamma-stable on the box
    code, out, _ = run(capsys, "--poly", "q*s^2 + s + 1", "--param", "q=-1:1")
    assert code == 3 and "NOT Gamma-stable" in out
    assert "q = 0 (the leading coefficient vanishes there" in out
    code, out, _ = run(capsys, "--poly", "q*s^2 + s + 1", "--param", "q=-1:1", "--json")
    data = json.loads(out)
    assert data["witness_kind"] == "degree drop" and data["witness_root"] is None
    assert data["margin_upper"] == 0


def test_printed_bracket_is_rounded_outwards():
    # 10 significant digits, down for the proved bound and up for the witnessed one
    from mbd.gamma_cli import _rounded

    assert _rounded(2.17341234567891, "ROUND_FLOOR") == "2.173412345"
    assert _rounded(2.17341234567891, "ROUND_CEILING") == "2.173412346"
    assert _rounded(100.0, "ROUND_FLOOR") == "100"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--poly", "1/s + q", "--param", "q=0:1"], "not a polynomial in s"),
        (["--poly", "s^2 + k*s + q", "--param", "q=0:1"], "unknown name 'k' at column 7"),
        (["--poly", "s^2 + q*s + 1", "--param", "q=1:0"], "inverted"),
        (["--poly", "s^2 + q*s + 1", "--param", "q=1:1"], "empty"),
        (["--poly", "s^2 + q*s + 1", "--param", "q=1:2", "--sigma", "-1"], "left half plane"),
        (["--poly", "s^2 + q*s + 1", "--param", "q=1:2", "--radius", "3"], "right half plane"),
        (["--poly", "s^2 + q*s + 1", "--param", "q=1:2", "--hyperbola", "1"], "SIGMA,ZETA"),
        (["gamma_seed", "--uncertain", "nope"], "no parameter 'nope'"),
        (["--poly", "s + 1"], "at least one"),
    ],
)
def test_bad_input_is_an_error_not_a_verdict(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 1 and out == ""
    assert message in err


def test_library_model_with_default_and_explicit_ranges(capsys):
    code, out, _ = run(capsys, "gamma_seed", "--json")
    assert code == 0 and json.loads(out)["stable"]
    code, out, _ = run(capsys, "gamma_seed", "--uncertain", "q1=-15:1", "--json")
    data = json.loads(out)
    assert code == 3 and abs(data["critical"]["q1"] + 744 / 52) < 1e-6


def test_grid_method_on_a_dask_cluster(capsys):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        code, out, _ = run(
            capsys,
            "--poly",
            WORKED_EXAMPLE,
            "--param",
            "q1=-15:1",
            "--method",
            "grid",
            "--grid",
            "301",
            "--json",
            "--scheduler",
            cluster.scheduler_address,
        )
    data = json.loads(out)
    assert code == 3 and data["method"] == "grid"
    k_star = (744 / 52 - 7) / 8
    assert data["margin"] <= k_star <= data["margin_upper"] <= k_star * (1 + 1e-6)


MULTILINEAR = "s^4 + (3+q1*q2)*s^3 + (5 + q2*q3 + q1)*s^2 + (3 + q1*q3)*s + 1 + q1*q2*q3"
BOX = ["--param", "q1=-0.8:0.8", "--param", "q2=-0.8:0.8", "--param", "q3=-0.8:0.8"]


def test_bracket_is_printed_and_unknown_has_its_own_exit_code(capsys):
    code, out, _ = run(capsys, "--poly", MULTILINEAR, *BOX)
    assert code == 0 and "(proved)" in out
    assert "<= k* <=" in out and "lower bound proved by: zero exclusion" in out
    assert "upper bound witnessed by: q1 = " in out and "certified root" in out
    # one branch-and-bound cell proves nothing and the box holds no witness
    code, out, _ = run(capsys, "--poly", MULTILINEAR, *BOX, "--budget", "1", "--json")
    data = json.loads(out)
    assert code == 4 and data["stable"] == "unknown"
    assert data["margin"] < 1 < data["margin_upper"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--poly", "s^2 + s + 1", "--param", "q=0:1"], "do not appear"),
        (["--poly", "s^2 + q*s + 1", "--param", "q=1:2", "--slice", "z=3"], "--slice z"),
        (["--poly", "s^2 + q*s + 1", "--param", "q=1:2", "--slice", "q=1.5"], "--slice q"),
        (["--poly", "q*s^2 + r*s + u", "--param", "q=1:2", "--param", "r=1:2", "--param",
          "u=1:2", "--slice", "u=9"], "outside its range"),
        (["--poly", "s^2 + q*s + 1", "--param", "q=1:2", "--plane", "q,z"], "--plane"),
        (["--poly", "s^2 + q*s + 1", "--param", "q=0:1e400"], "finite"),
        (["--poly", "s^2 + q*s + 1", "--param", "q=-1e306:1e306"], "overflows"),
        (["--poly", "s**100 + q", "--param", "q=1:2"], "exponent 100"),
        (["--poly", "s**50 + q", "--param", "q=1:2"], "--max-degree: P has degree 50"),
        (["--poly", "s^2 + q*s + 1", "--param", "q=1:2", "--budget", "0"], "--budget"),
    ],
)  # fmt: skip
def test_hostile_gamma_input_gets_one_line(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 1 and out == ""
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and message in lines[0], err


def test_high_degree_runs_when_asked_and_ends():
    # the way out of the degree limit: raise it; the work is bounded by the degree
    p = __import__("mbd.analysis.polynomial", fromlist=["x"]).from_expression("s**44 + q", ["q"])
    from mbd.analysis.box import ParameterBox
    from mbd.analysis.gamma import analyse
    from mbd.analysis.regions import Hurwitz

    r = analyse(p, Hurwitz(), ParameterBox.parse(["q=1:2"]), max_degree=44)
    assert r.stable is False and r.margin_upper == 0.0  # s^44 + q has roots in Re s > 0

"""Analysis on the IR: robust Gamma-stability of uncertain loops.

The theory and its sources are in docs/THEORY.md §13 (robust stability); ``mbd gamma`` is
:mod:`mbd.gamma_cli`, above the catalog that loads its MODEL.  The servo cascade's design
is part of the robot models (:mod:`mbd.models.robots.servo_tuning`), since a library model
is built with it; the
Gamma examples are library models too (:mod:`mbd.models.gamma_examples`).

Public API (each name is imported on first use):

- the verdict (:mod:`~mbd.analysis.gamma`): :func:`analyse` a polynomial family on a
  box and region, giving a :class:`GammaResult` (``stable`` is ``True`` only with a proof,
  ``False`` only with a witness, else :data:`UNKNOWN`);
- its proofs: :func:`margin_bracket` (:mod:`~mbd.analysis.margin`), the certified bracket
  ``k_lo <= k* <= k_hi`` of the box scaling margin as a :class:`MarginBracket`;
  :func:`exclude_zero` (:mod:`~mbd.analysis.certificate`), zero exclusion with Bernstein
  bounds over whole cells of frequency and parameters, giving a :class:`ZeroExclusion`;
- characteristic polynomials (:mod:`~mbd.analysis.polynomial`): :class:`CharPoly` from
  :func:`from_expression`, :func:`from_transfer_function` or :func:`from_system`;
  :class:`PolynomialError`;
- the uncertainty box (:mod:`~mbd.analysis.box`): :class:`ParameterBox`,
  :class:`BoxError`;
- Gamma regions (:mod:`~mbd.analysis.regions`): :class:`Region` and :class:`Hurwitz`,
  :class:`HalfPlane`, :class:`Sector`, :class:`Disc`, :class:`UnitDisc`,
  :class:`Hyperbola`, :class:`Intersection`, built by :func:`gamma_region`;
  :class:`RegionError`;
- the tests behind it: :func:`hurwitz_stable` (vectorised Routh,
  :mod:`~mbd.analysis.routh`); exact crossings :func:`segment_crossings`,
  :func:`stability_intervals`, :func:`boundary_1d`, :func:`boundary_2d` with
  :class:`BoundaryResult` (:mod:`~mbd.analysis.boundary`); :func:`kharitonov_polynomials`
  and :func:`vertex_edge_test` (:mod:`~mbd.analysis.kharitonov`); :func:`value_sets`
  (zero exclusion, :mod:`~mbd.analysis.zero_exclusion`); the gridded sweep's
  :class:`SweepResult` (the function itself is :func:`mbd.analysis.sweep.sweep`, not
  re-exported because its module has the same name);
- figures (:mod:`~mbd.analysis.gamma_plots`): :func:`plot_report`.

Example
-------
The worked example of docs/THEORY.md §13.8: robustly Hurwitz on ``q1 in [0, 1]``; the box
can be scaled about its centre by ``k* = 385/13 = 29.615...`` before a root reaches the
imaginary axis, and the result brackets ``k*`` with a proof below and a witness above:

>>> from mbd.analysis import Hurwitz, ParameterBox, analyse, from_expression
>>> p = from_expression("(39 + 2*q1)*s^3 + 54*s^2 + (14.5 + q1)*s + 1", ["q1"])
>>> result = analyse(p, Hurwitz(), ParameterBox.parse(["q1=0:1"]))
>>> result.stable, result.margin <= 385 / 13 <= result.margin_upper
(True, True)
>>> result.certificate.split(" (")[0], "exact rational arithmetic" in result.certificate
('zero exclusion on the boundary of Gamma with Bernstein bounds', True)
"""

from mbd._lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "mbd.analysis.gamma": ["UNKNOWN", "GammaResult", "analyse"],
        "mbd.analysis.margin": ["MarginBracket", "margin_bracket"],
        "mbd.analysis.certificate": ["ZeroExclusion", "exclude_zero"],
        "mbd.analysis.polynomial": [
            "CharPoly",
            "PolynomialError",
            "from_expression",
            "from_system",
            "from_transfer_function",
        ],
        "mbd.analysis.box": ["BoxError", "ParameterBox"],
        "mbd.analysis.regions": [
            "Disc",
            "HalfPlane",
            "Hurwitz",
            "Hyperbola",
            "Intersection",
            "Region",
            "RegionError",
            "Sector",
            "UnitDisc",
            "gamma_region",
        ],
        "mbd.analysis.routh": ["hurwitz_stable"],
        "mbd.analysis.boundary": [
            "BoundaryResult",
            "boundary_1d",
            "boundary_2d",
            "segment_crossings",
            "stability_intervals",
        ],
        "mbd.analysis.kharitonov": ["kharitonov_polynomials", "vertex_edge_test"],
        "mbd.analysis.zero_exclusion": ["value_sets"],
        "mbd.analysis.sweep": ["SweepResult"],
        "mbd.analysis.gamma_plots": ["plot_report"],
    },
)

"""Modelica functions executed by the import: statement order across variables, bounded
``for`` loops with carried values, an ``if`` inside a loop, nested loops and reductions
(an inner range that reads the outer index), a loop's iteration bound and the bound of all
loop iterations of the functions of one import.

Each expected value is the function traced by hand (written beside it), and a function
of a parameter is checked at a second value of that parameter (given at import) through
the simulation, against the analytic solution of ``der(x) = -n x``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbd.models.modelica import UnsupportedConstruct, import_class
from mbd.simulation import simulate

FUNCTIONS = """
package Functions
  function interleaved "definitions of two variables in turn"
    input Real a;
    output Real y;
  protected
    Real r;
  algorithm
    y := 1;
    r := a;
    y := y + r;
  end interleaved;

  function carried "values carried through a loop and read after it"
    input Real a;
    output Real y;
  protected
    Real r = a;
    Real z;
  algorithm
    y := 0;
    for i in 1:3 loop
      r := r / 2 + i;
      y := y + r;
    end for;
    z := y + r;
    y := z * 2;
  end carried;

  function halvings "how often a halves to 1 or below, within 100 iterations"
    input Real a;
    output Real y;
  protected
    Real r = a;
  algorithm
    y := 0;
    for i in 1:100 loop
      if r > 1 then
        r := r / 2;
        y := y + 1;
      end if;
    end for;
  end halvings;

  function triangle "nested loops, the inner range read from the outer index"
    input Real a;
    output Real y;
  algorithm
    y := 0;
    for i in 1:3 loop
      for j in 1:i loop
        y := y + a * j;
      end for;
    end for;
  end triangle;

  function grid "one loop over two indices"
    input Real a;
    output Real y;
  algorithm
    y := 0;
    for i in 1:3, j in 1:2 loop
      y := y + a * i * j;
    end for;
  end grid;

  function tooLong
    input Real a;
    output Real y;
  algorithm
    y := a;
    for i in 1:200000 loop
      y := y + 1;
    end for;
  end tooLong;

  function count400 "y + 400, in 400 steps"
    input Real a;
    output Real y;
  algorithm
    y := a;
    for j in 1:400 loop
      y := y + 1;
    end for;
  end count400;

  function tooDeep "each loop within the bound, a call of a looping function in a loop beyond it"
    input Real a;
    output Real y;
  algorithm
    y := a;
    for i in 1:400 loop
      y := count400(y);
    end for;
  end tooDeep;

  model Interleaved
    parameter Real n = interleaved(1.5);
    Real x(start = 1, fixed = true);
  equation
    der(x) = -n * x;
  end Interleaved;

  model Carried
    parameter Real n = carried(10);
    Real x(start = 1, fixed = true);
  equation
    der(x) = -n * x;
  end Carried;

  model Halvings
    parameter Real a = 10;
    parameter Real n = halvings(a);
    Real x(start = 1, fixed = true);
  equation
    der(x) = -n * x;
  end Halvings;

  model Nested
    parameter Real n = triangle(1);
    parameter Real m = grid(1);
    parameter Real k = sum(sum(i * j for j in 1:2) for i in 1:3);
    Real x(start = 1, fixed = true);
  equation
    der(x) = -n * m * k * x;
  end Nested;

  model TooLong
    parameter Real n = tooLong(1);
    Real x(start = 1, fixed = true);
  equation
    der(x) = -n * x;
  end TooLong;

  model TooDeep
    parameter Real n = tooDeep(1);
    Real x(start = 1, fixed = true);
  equation
    der(x) = -n * x;
  end TooDeep;
end Functions;
"""


@pytest.fixture(scope="module")
def functions(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("modelica") / "Functions.mo"
    path.write_text(FUNCTIONS)
    return str(path)


def _parameter(system, name: str) -> float:
    (found,) = [p for p in system.parameters if p.name == name]
    return float(found.value)


def test_definitions_of_two_variables_in_turn(functions):
    system = import_class(f"{functions}:Functions.Interleaved")
    assert _parameter(system, "n") == 2.5  # y = 1 + 1.5


def test_a_for_loop_carries_its_values_and_they_are_read_after_it(functions):
    # r, y: (6, 6), (5, 11), (5.5, 16.5); z = 22; y = 44
    system = import_class(f"{functions}:Functions.Carried")
    assert _parameter(system, "n") == 44.0


def test_an_if_inside_a_loop_at_two_values_of_its_argument(functions):
    system = import_class(f"{functions}:Functions.Halvings")
    assert _parameter(system, "n") == 4.0  # 10, 5, 2.5, 1.25, 0.625
    # a = 3 given at import halves twice (1.5, 0.75): der(x) = -2 x
    system = import_class(f"{functions}:Functions.Halvings", parameters={"a": 3.0})
    res = simulate(system, 1.0, dt=0.5, method="cvodes", rtol=1e-10, atol=1e-12)
    assert float(np.asarray(res["x"])[-1]) == pytest.approx(math.exp(-2.0), rel=1e-7)


def test_nested_loops_and_reductions_run_the_inner_range_per_outer_index(functions):
    system = import_class(f"{functions}:Functions.Nested")
    assert _parameter(system, "n") == 10.0  # 1 + (1 + 2) + (1 + 2 + 3)
    assert _parameter(system, "m") == 18.0  # (1 + 2 + 3) (1 + 2)
    assert _parameter(system, "k") == 18.0  # the same grid as a nested reduction


def test_a_loop_beyond_the_iteration_bound_is_refused(functions):
    with pytest.raises(UnsupportedConstruct, match="a loop of 200000 iterations"):
        import_class(f"{functions}:Functions.TooLong")


def test_nested_loops_beyond_the_bound_of_all_function_iterations_are_refused(functions):
    # 400 + 400 x 400 iterations: each loop alone is within MAX_ELEMENTS
    with pytest.raises(UnsupportedConstruct, match="more than 100000 loop iterations"):
        import_class(f"{functions}:Functions.TooDeep")

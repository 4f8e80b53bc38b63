"""The one public surface, ``import krasovskii as kr`` (issue 16).

* every name of ``kr.__all__`` resolves, lazily (``import krasovskii`` imports no numpy),
  and has a numpydoc docstring;
* the flat paths of 0.1 (``krasovskii.spectrum``, ``krasovskii.io``, ...) are gone: they
  raise ImportError, and ``from krasovskii import spectrum`` is the function whatever was
  imported before;
* the docstring examples of the modules behind ``kr.__all__`` run (doctest), with
  DeprecationWarning an error;
* gain files are written and read by the library (``kr.write_gain_file`` /
  ``kr.read_gain_file``), with one-line errors naming the file.
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import json
import subprocess
import sys
import warnings
from enum import Enum

import numpy as np
import pytest

import krasovskii as kr

#: the flat modules of 0.1 (deleted in 0.2; their homes are in the layers)
OLD_FLAT_PATHS = ["expressions", "basis", "kernels", "system", "supply", "uncertainty", "solve",
                  "results", "stability", "dissipativity", "synthesis", "sweep", "spectrum",
                  "frequency", "simulate", "io", "cli", "plot", "report", "reproduce"]

#: public names whose docstrings may lack a numpydoc section (Parameters / Returns for a
#: function, Attributes / Parameters for a class): none.  The mechanism stays: the test
#: fails when a name here is fixed (so the list only shrinks) and when a name not listed
#: lacks its sections, so a new public name comes with its sections.
KNOWN_DOC_GAPS: set = set()

def _public():
    return [n for n in kr.__all__ if not n.startswith("__")]


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", code],
                          capture_output=True, text=True, timeout=300)


# ------------------------------------------------------------------ the names
def test_every_public_name_resolves_and_is_listed_once():
    names = _public()
    assert len(names) == len(set(names)) >= 80
    for name in names:
        assert getattr(kr, name) is not None, name
    assert set(dir(kr)) >= set(kr.__all__)
    ns = {}
    exec("from krasovskii import *", ns)
    assert set(names) <= set(ns)


@pytest.mark.parametrize("name", ["DelaySystem", "KernelBasis", "SupplyRate", "Uncertainty",
                                  "system_from_kernels", "analyze_stability",
                                 
                                  "synthesize", "stability_intervals", "certify_windows",
                                  "LMIJudge", "SpectralJudge", "spectrum", "spectral_abscissa",
                                  "spectral_verdict", "characteristic_matrix", "l2_gain",
                                  "frequency_response", "simulate", "stability_chart",
                                  "monte_carlo", "prove_interval", "prove_windows",
                                  "read_system_file", "example_path", "write_system_file",
                                  "read_gain_file", "write_gain_file", "gain_as_statespace",
                                  "plot_roots", "plot_sigma", "plot_abscissa_chart",
                                  "KrasovskiiError", "LimitError", "limits"])
def test_what_a_user_needs_is_public(name):
    assert name in kr.__all__


def _sections(doc: str) -> set:
    lines = doc.splitlines()
    return {lines[k].strip() for k in range(len(lines) - 1)
            if lines[k + 1].strip() and set(lines[k + 1].strip()) == {"-"}
            and len(lines[k + 1].strip()) >= len(lines[k].strip()) > 0}


def _doc_gap(obj) -> str:
    """What the numpydoc docstring of ``obj`` lacks ("" when nothing)."""
    doc = inspect.getdoc(obj) or ""
    if not doc.strip() or not doc.splitlines()[0].strip():
        return "no summary line"
    if inspect.ismodule(obj) or (inspect.isclass(obj) and issubclass(obj, (BaseException, Enum))):
        return ""
    have = _sections(doc)
    if inspect.isclass(obj):
        return "" if have & {"Attributes", "Parameters"} else "no Attributes/Parameters"
    params = [p for p in inspect.signature(obj).parameters.values()
              if p.kind not in (p.VAR_POSITIONAL,)]
    missing = [s for s in ("Parameters", "Returns") if s not in have
               and (s == "Returns" or params)]
    return ", ".join(f"no {s}" for s in missing)


def test_every_public_name_has_a_numpydoc_docstring():
    gaps = {n: _doc_gap(getattr(kr, n)) for n in _public()}
    new = {n: g for n, g in gaps.items() if g and n not in KNOWN_DOC_GAPS}
    fixed = sorted(n for n in KNOWN_DOC_GAPS if not gaps.get(n))
    assert not new, f"public names without a numpydoc docstring: {new}"
    assert not fixed, f"documented now, remove from KNOWN_DOC_GAPS: {fixed}"


def test_the_docstring_check_sees_a_gap():
    def f(x):
        """Only a summary."""
    def g(x):
        """A summary.

        Parameters
        ----------
        x : int

        Returns
        -------
        int
        """
    assert _doc_gap(f) == "no Parameters, no Returns"
    assert _doc_gap(g) == ""


def test_no_public_function_takes_more_than_ten_parameters():
    over = {n for n in _public() if callable(getattr(kr, n))
            and not inspect.isclass(getattr(kr, n))
            and len(inspect.signature(getattr(kr, n)).parameters) > 10}
    assert not over, over


# ------------------------------------------------------------------ lazy, and no aliases
def test_import_krasovskii_is_lazy():
    proc = _run("import sys, krasovskii, krasovskii._interface.cli\n"
                "heavy = [m for m in ('numpy', 'scipy', 'cvxpy', 'sympy') if m in sys.modules]\n"
                "assert not heavy, heavy\n"
                "import krasovskii as kr\n"
                "kr.DelaySystem\n"
                "assert 'numpy' in sys.modules and 'cvxpy' not in sys.modules\n")
    assert proc.returncode == 0, proc.stderr


def test_old_flat_paths_raise_import_error():
    code = ("import importlib, krasovskii\n"
            "import krasovskii._judges.spectrum, krasovskii._interface.files\n"
            f"for old in {OLD_FLAT_PATHS!r}:\n"
            "    try:\n"
            "        importlib.import_module('krasovskii.' + old)\n"
            "    except ModuleNotFoundError as exc:\n"
            "        assert exc.name == 'krasovskii.' + old, exc\n"
            "    else:\n"
            "        raise AssertionError('krasovskii.' + old + ' still imports')\n"
            "print('ok')\n")
    proc = _run(code)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_public_functions_are_functions_whatever_was_imported_before():
    # the 0.1 alias finder made `from krasovskii import spectrum` a module after
    # `import krasovskii.spectrum`; every submodule is imported first here
    code = ("import importlib, pkgutil, krasovskii\n"
            "for m in pkgutil.walk_packages(krasovskii.__path__, 'krasovskii.'):\n"
            "    if not m.name.endswith('__main__'):\n"
            "        importlib.import_module(m.name)\n"
            "from krasovskii import spectrum, simulate, l2_gain, synthesize, DelaySystem\n"
            "import krasovskii as kr\n"
            "for f in (spectrum, simulate, l2_gain, synthesize, kr.spectrum, kr.simulate):\n"
            "    assert callable(f) and not isinstance(f, type(kr)), f\n"
            "s = DelaySystem(A1=[[-1.0]], A2=[[0.5]])\n"
            "print(round(spectrum(s, 1.0).abscissa, 6), round(kr.spectral_abscissa(s, 1.0), 6))\n")
    proc = _run(code)
    assert proc.returncode == 0, proc.stderr
    a1, a2 = (float(x) for x in proc.stdout.split())
    # x' = -x + x(t-1)/2: the real root of s + 1 - e^{-s}/2 = 0 (independent: scipy)
    from scipy.optimize import brentq
    ref = brentq(lambda s: s + 1 - 0.5 * np.exp(-s), -1, 0)
    assert a1 == a2 and abs(a1 - ref) < 2e-6


# ------------------------------------------------------------------ docstring examples
def _modules_behind_all():
    out = set()
    for name in _public():
        obj = getattr(kr, name)
        mod = obj.__name__ if inspect.ismodule(obj) else getattr(obj, "__module__", None)
        if mod and mod.startswith("krasovskii"):
            out.add(mod)
    return sorted(out | {"krasovskii"})


@pytest.mark.parametrize("module", _modules_behind_all())
def test_docstring_examples_run(module):
    mod = importlib.import_module(module)
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        res = doctest.testmod(mod, optionflags=flags, report=True, verbose=False,
                              extraglobs={"kr": kr})
    assert res.failed == 0, f"{res.failed} of {res.attempted} examples of {module} failed"


def test_the_doctests_cover_the_public_examples():
    tried = 0
    for module in _modules_behind_all():
        for t in doctest.DocTestFinder().find(importlib.import_module(module)):
            tried += sum(1 for e in t.examples if not e.options.get(doctest.SKIP))
    assert tried >= 15


# ------------------------------------------------------------------ gain files
def test_gain_file_round_trip_of_a_design(tmp_path, ex421_system):
    design = kr.synthesize(ex421_system, 1.0)
    path = kr.write_gain_file(tmp_path / "K.json", design, source="example_4_2_1.toml")
    data = json.loads((tmp_path / "K.json").read_text())
    assert data["format"] == "krasovskii-gain/1" and data["file"] == "example_4_2_1.toml"
    assert data["robust"] is False and data["certified"] == bool(design.certified)
    g = kr.read_gain_file(path, ex421_system)
    assert isinstance(g, kr.GainFile)
    assert np.array_equal(g.K, design.K)  # the floats themselves, not a rounding
    assert g.gamma == design.gamma and g.delay == 1.0 and g.source == str(path)
    assert g.meta["supply"] == design.supply


def test_gain_file_of_a_bare_matrix_and_a_bare_list(tmp_path):
    p = kr.write_gain_file(tmp_path / "K.json", [[1.5, -2.0]], delay=0.5)
    g = kr.read_gain_file(p)
    assert g.K.tolist() == [[1.5, -2.0]] and g.gamma is None and g.delay == 0.5
    (tmp_path / "bare.json").write_text("[1.5, -2.0]")
    assert kr.read_gain_file(tmp_path / "bare.json").K.shape == (1, 2)


@pytest.mark.parametrize("text, error, pattern", [
    (None, kr.SystemFileError, r"missing\.json: no such file$"),
    ("K = 1", kr.SystemFileError, r"K\.json: not JSON"),
    ('{"gain": [[1, 2]]}', kr.SystemFileError, r"K\.json: expected a JSON object with a key"),
    ('{"K": [[1, 2, 3]]}', kr.DimensionError, r"K\.json: K: expected a 1 x 2 matrix"),
    ('{"K": [[1, "a"]]}', kr.ValidationError, r"K\.json: K: expected a numeric 1 x 2 matrix"),
    ('{"K": [[1, 2]], "gamma": "big"}', kr.SystemFileError,
     r"K\.json: \"gamma\" must be a finite number or null"),
    ('{"K": [[1e999, 2]]}', kr.ValidationError, r"K\.json: K: expected finite entries"),
])
def test_bad_gain_files_are_one_line_errors(tmp_path, ex421_system, text, error, pattern):
    path = tmp_path / ("missing.json" if text is None else "K.json")
    if text is not None:
        path.write_text(text)
    with pytest.raises(error, match=pattern) as info:
        kr.read_gain_file(path, ex421_system)
    assert "\n" not in str(info.value) and str(info.value).startswith(str(path))


def test_a_gain_for_a_system_without_input_is_refused(tmp_path, ex41_system):
    p = kr.write_gain_file(tmp_path / "K.json", [[1.0]])
    with pytest.raises(kr.ValidationError, match="no control input"):
        kr.read_gain_file(p, ex41_system)


def test_write_gain_file_refuses_what_it_could_not_read_back(tmp_path):
    with pytest.raises(kr.ValidationError, match="K: expected a gain matrix"):
        kr.write_gain_file(tmp_path / "K.json", None)
    with pytest.raises(kr.ValidationError, match="expected finite entries"):
        kr.write_gain_file(tmp_path / "K.json", [[np.nan, 1.0]])
    with pytest.raises(kr.ValidationError, match="gamma: expected a finite number"):
        kr.write_gain_file(tmp_path / "K.json", [[1.0]], gamma=float("inf"))
    with pytest.raises(kr.SystemFileError, match="cannot write"):
        kr.write_gain_file(tmp_path / "no" / "such" / "K.json", [[1.0]])
    assert not (tmp_path / "K.json").exists()

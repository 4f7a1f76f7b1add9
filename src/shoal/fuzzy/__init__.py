"""A small, fast Mamdani fuzzy inference engine, with MATLAB ``.fis`` files in and out.

A :class:`MamdaniSystem` has any number of inputs and one output, each a :class:`FuzzyVariable`
with named membership functions (triangular, trapezoidal, Gaussian); rules join one set of each
input (or any) to one output set. Inference follows Mamdani: AND by minimum or product,
implication by minimum (each output set clipped at its rule's strength), aggregation by maximum
over the output universe sampled at ``resolution`` points, then defuzzification by centroid,
bisector, or the mean, smallest or largest of the maxima.

Evaluation is compiled with numba and vectorised over a batch of inputs; since all rules with
the same consequent clip the same curve, the aggregation works on one strength per output set.
:meth:`MamdaniSystem.query_table` compiles the whole controller to the classic fuzzy control
query table.

References
----------
.. [1] E. H. Mamdani, S. Assilian, "An experiment in linguistic synthesis with a fuzzy logic
   controller", Int. J. Man-Machine Studies 7(1), 1975.
.. [2] MathWorks, Fuzzy Logic Toolbox, "Fuzzy Inference Process" and the FIS file format.

Two semantics. The compiled :class:`MamdaniSystem` (the paper's controllers inside shoal run on
it) defuzzifies the sampled output as a piecewise-linear curve, as scikit-fuzzy does. A
:class:`FisSystem` (what :func:`read_fis` returns) evaluates a ``.fis`` file as MATLAB does:
every MATLAB membership shape, OR rules, NOT, weights, the file's methods, and MATLAB's
``defuzz`` on the sampled universe (``semantics="piecewise"`` for the other). The two agree
exactly for the paper's mean-of-maxima controllers, and differ by a few hundredths of a gear
for centroid (:mod:`shoal.fuzzy.matlab`).

The package: :mod:`~shoal.fuzzy.membership` (sets and variables),
:mod:`~shoal.fuzzy.defuzzification`, :mod:`~shoal.fuzzy.inference` (the compiled kernels),
:mod:`~shoal.fuzzy.system` (rules, systems, query tables), :mod:`~shoal.fuzzy.matlab`
(MATLAB's inference) and :mod:`~shoal.fuzzy.fis` (MATLAB files).
"""

from .defuzzification import DEFUZZIFICATION_METHODS, defuzzify
from .fis import read_fis, write_fis
from .matlab import FisRule, FisSystem, matlab_defuzz
from .membership import ALL_SHAPES, FuzzyVariable, MembershipFunction
from .system import MamdaniSystem, QueryTable, Rule

__all__ = [
    "ALL_SHAPES",
    "DEFUZZIFICATION_METHODS",
    "FisRule",
    "FisSystem",
    "FuzzyVariable",
    "MamdaniSystem",
    "MembershipFunction",
    "QueryTable",
    "Rule",
    "defuzzify",
    "matlab_defuzz",
    "read_fis",
    "write_fis",
]

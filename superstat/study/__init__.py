"""The Beck test as one Python path: :func:`plan`, :func:`beck_test` and their results.

* :func:`plan` -> :class:`Plan`: the settings of a run of any scene under a
  scheme, chosen from the theory, with what they are expected to give.
* :func:`beck_test` -> :class:`BeckResult`: plan, simulate, analyse; the
  result prints (``.table()``), serialises (``.to_dict()``) and draws
  (``.plot(outdir)``).
"""

from superstat.study.beck import INFERENCE, beck_test
from superstat.study.plan import QUANTITIES, Plan, plan
from superstat.study.result import BeckResult

__all__ = ["plan", "Plan", "beck_test", "BeckResult", "QUANTITIES", "INFERENCE"]

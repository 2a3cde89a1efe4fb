"""Everything specific to Fang, Li & Jeary (2003): the paper's structures and
values, Table 1/2, the reproduction report. May use every layer below it.
"""

from .examples import PAPER_S0

__all__ = ["PAPER_S0"]

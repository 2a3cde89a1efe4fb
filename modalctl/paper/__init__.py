"""Everything specific to Fang, Li & Jeary (2003): the paper's structures and
values, Table 1/2, the reproduction report. May use every layer below it.
"""

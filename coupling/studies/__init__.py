"""Studies over many runs: the paper's twelve experiments beside its numbers (:mod:`.report`),
sweeps on Dask (:mod:`.sweep`), the robustness map (:mod:`.robustness`, its page
:mod:`.robustness_doc`) and the paper's five conclusions as tests (:mod:`.conclusions`).

Modules here may import everything below them (runs, cases, figures, the LLP); only the API and
the command line import them.
"""

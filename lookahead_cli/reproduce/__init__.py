"""``lookahead reproduce``: the whole study, resumable stage by stage.

:mod:`.profile` (the budget), :mod:`.plan` (the stages from a profile), :mod:`.stages`
(fingerprints and stage state), :mod:`.invoke` (running one command in-process),
:mod:`.runner` (the loop), :mod:`.report` and :mod:`.paper` (the study report with the
paper's figures).
"""

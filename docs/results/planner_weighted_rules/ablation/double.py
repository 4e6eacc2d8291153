"""Monkeypatch: the old refinement (one re-solve on twice the samples)."""
import os
import planners.one_stage as OS
def refine_double(req, setting, layout, x, chk, msg, **kw):
    checker = OS.check_setting(setting, req)
    x2, it2, ok2, msg2 = OS.optimise(req, setting, layout, x, 2 * req.per_segment, **kw)
    chk2 = OS._check_x(checker, req, layout, x2)
    if chk2.ok or chk2.max_violation < chk.max_violation:
        return x2, it2, ok2, chk2, msg2
    return x, it2, True, chk, msg
if os.environ.get("REFINE") == "double":
    OS.refine = refine_double

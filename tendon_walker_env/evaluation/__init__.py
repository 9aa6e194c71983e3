"""Judging walks: deterministic evaluation of a policy and of the nominal controller on the
same seeds (:mod:`.evaluator`), and the evaluation suite against the analytic model
(:mod:`.suite`: workers, matching, tables, plots)."""

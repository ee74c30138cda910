"""PETSc solver helpers: convergence checks that never let a failed solve pass silently."""
from __future__ import annotations

from macro.fem_import import PETSc

_REASONS = {v: k for k, v in PETSc.KSP.ConvergedReason.__dict__.items() if isinstance(v, int)}


def check_converged(ksp: "PETSc.KSP", what: str, error: type[Exception]) -> None:
    """Raise `error` with the PETSc reason when the KSP diverged."""
    reason = ksp.getConvergedReason()
    if reason <= 0:
        name = _REASONS.get(reason, str(reason))
        raise error(f"{what} linear solve failed: {name} after {ksp.getIterationNumber()} iterations")

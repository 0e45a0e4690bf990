"""Block library. Importing this package registers every built-in block type."""
from importlib import import_module

_MODULES = (
    "math", "sources", "nonlinear", "linear", "controllers", "robots", "ode", "pyblock",
    "predictors", "kbc", "nncontrol", "closed_chain", "cylindrical", "fmu", "delay_loss", "transport",
    "two_arm_servo", "nnbc", "kbc_multi", "collision",
)

for _name in _MODULES:
    try:
        import_module(f"{__name__}.{_name}")
    except ModuleNotFoundError as exc:  # a family not written yet must not hide the others
        if exc.name != f"{__name__}.{_name}":
            raise

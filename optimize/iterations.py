"""IPOPT's iterations told to whoever listens (progress only, never steering): `iteration_listeners`,
a list of callables `listener({"iteration", "objective"})` the app layer registers (activegear.progress),
and `IterationCallback`, the nlpsol `iteration_callback` that calls them at each iteration and always
answers "go on" (a listener's error is ignored), so the iterates are the same with or without it.
One module for every NLP of optimize/ (nlp, pid). No file I/O, no printing.
"""
from __future__ import annotations

import casadi as ca

iteration_listeners: list = []  # callables listener({"iteration", "objective"}), see the module docstring


class IterationCallback(ca.Callback):
    """nlpsol's iteration_callback: tells `iteration_listeners` of each IPOPT iteration; returns 0
    (go on) whatever they do."""

    def __init__(self, name: str, n_x: int, n_g: int):
        ca.Callback.__init__(self)
        self.n_x, self.n_g, self.count = n_x, n_g, 0
        self.construct(name, {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.n_x)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.n_g)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        iteration, self.count = self.count, self.count + 1
        if iteration_listeners:
            info = {"iteration": iteration, "objective": float(arg[1])}
            for listener in list(iteration_listeners):
                try:
                    listener(info)
                except Exception:  # noqa: BLE001 - reporting never stops a solve
                    pass
        return [0]

"""A PI controller as plain Python for diagrams/examples/python_block.yaml (state: the integral)."""
import numpy as np

KP, KI, TS = 3.0, 2.0, 0.1


def outputs(t, z, u):
    integral = z[0] + TS * u["e"][0]
    return {"u": np.array([KP * u["e"][0] + KI * integral])}


def update(t, z, u):
    return np.array([z[0] + TS * u["e"][0]])

"""The layers the tabular networks share (the Q-network, the actor-critic): a one-hot state,
an optional hidden ReLU layer, fully connected heads, and their exact gradients.

A one-hot input times a weight matrix is that matrix's row of the state, so the forward pass is
a row lookup and the input layer's gradient a scatter-add into the states' rows.
"""
from __future__ import annotations

import numpy as np


def hidden_layer(params, states: np.ndarray):
    """(pre-activation, ReLU activity) of the hidden layer ``w_hidden`` (+ ``b_hidden``), or
    (None, None) for a network without one."""
    if 'w_hidden' not in params:
        return None, None
    pre = params['w_hidden'][states]
    if 'b_hidden' in params:
        pre = pre + params['b_hidden']
    return pre, np.maximum(pre, 0.0)


def head(params, states: np.ndarray, body, weight: str, bias: str | None = None) -> np.ndarray:
    """``body @ W (+ b)``, with ``body`` the hidden activity, or the one-hot rows of ``W``
    when there is no hidden layer (``body`` None). A fresh array either way."""
    out = params[weight][states] if body is None else body @ params[weight]
    if bias is not None and bias in params:
        out = out + params[bias]
    return out


def head_gradient(params, states: np.ndarray, body, weight: str, d_out: np.ndarray):
    """The gradient of a head's weights given the gradient ``d_out`` of its outputs."""
    if body is None:
        grad = np.zeros_like(params[weight])
        np.add.at(grad, states, d_out)
        return grad
    return body.T @ d_out


def hidden_gradients(params, states: np.ndarray, pre: np.ndarray, d_body: np.ndarray) -> dict:
    """The gradients of ``w_hidden`` (and ``b_hidden``) given that of the hidden activity."""
    d_pre = d_body * (pre > 0.0)
    grads = {}
    if 'b_hidden' in params:
        grads['b_hidden'] = d_pre.sum(axis=0)
    grads['w_hidden'] = np.zeros_like(params['w_hidden'])
    np.add.at(grads['w_hidden'], states, d_pre)
    return grads

"""Global-nearest-neighbour (GNN) association with chi-square gating.

A pair (track i, measurement j) is *gated* when its squared Mahalanobis distance
``d²_ij = yᵀ S⁻¹ y`` (y the innovation with wrapped azimuth, ``S = H P Hᵀ + R``) is at most
the chi-square quantile ``chi2.ppf(P_G, m)`` for the measurement's dimension m (3 with
azimuth, 2 without).

The assignment is solved by ``scipy.optimize.linear_sum_assignment`` over the gated pairs:
it first maximises the number of gated pairs assigned, then minimises the sum of the costs
``d²_ij + ln det S_ij``: the negative log-likelihood of the innovation up to a constant
(Blackman and Popoli 1999, "generalised statistical distance"). The ``ln det S`` term makes a
precise track win a measurement over a vague one at equal d². Candidates with and without
azimuth are compared on the same scale (azimuth in rad), which is an approximation, not a
likelihood ratio.

Tracks may carry a priority (the tracker gives confirmed and coasting tracks priority over
tentative ones). The assignment is then solved level by level, highest first, each level on
the measurements left by the levels before: a vague tentative track born from clutter next to
a real object cannot take the object's measurement from its confirmed track, which a single
maximum-cardinality assignment would do whenever the confirmed track also gates some other
measurement. Gating is done once for all pairs, so ``gated_pairs`` counts every pair.

Before the full d², pairs are pre-gated on each component alone: ``d² >= y_k² / S_kk`` for
any component k (Cauchy-Schwarz), so the pre-gate never drops a gated pair, and the 3 x 3
solves are only done for the candidates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from tracker.filters import BatchedEkf

__all__ = ["Association", "GnnAssociator", "MeasurementBatch", "MeasurementGroup"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True, slots=True)
class MeasurementGroup:
    """Measurements of one kind in a frame.

    Attributes:
        z: shape (K, m), ``[range_m, azimuth_rad, range_rate_mps]`` (m = 3) or
            ``[range_m, range_rate_mps]`` (m = 2).
        covariance: shape (K, m, m).
        index: shape (K,), the position of each measurement in the frame's batch.
        with_angle: True for m = 3.
    """

    z: FloatArray
    covariance: FloatArray
    index: IntArray
    with_angle: bool

    @property
    def size(self) -> int:
        return int(self.index.shape[0])


@dataclass(frozen=True, slots=True)
class MeasurementBatch:
    """All measurements of a frame, split by kind; ``n`` is the total count."""

    with_angle: MeasurementGroup
    no_angle: MeasurementGroup
    n: int

    def groups(self) -> tuple[MeasurementGroup, MeasurementGroup]:
        return (self.with_angle, self.no_angle)


@dataclass(frozen=True, slots=True)
class Association:
    """Result of one association.

    Attributes:
        track_index: shape (A,), rows (tracks) of the assigned pairs, ascending.
        measurement_index: shape (A,), batch positions of the assigned measurements.
        gated_pairs: number of (track, measurement) pairs inside the gate.
    """

    track_index: IntArray
    measurement_index: IntArray
    gated_pairs: int


class GnnAssociator:
    """GNN association of predicted tracks with one frame's measurements.

    Args:
        ekf: the filter that predicts measurements and residuals.
        gate_probability: P_G in (0, 1) of the chi-square gate.
    """

    def __init__(self, ekf: BatchedEkf, gate_probability: float) -> None:
        self._ekf = ekf
        self._gate = {m: float(chi2.ppf(gate_probability, m)) for m in (2, 3)}

    def gate_threshold(self, dim: int) -> float:
        """Chi-square gate on d² for a measurement of ``dim`` components."""
        return self._gate[dim]

    def associate(
        self,
        state: FloatArray,
        covariance: FloatArray,
        batch: MeasurementBatch,
        ego_speed_mps: float,
        priority: NDArray[np.integer] | None = None,
    ) -> Association:
        """Gate and assign.

        Args:
            state: (T, 4) predicted track states. covariance: (T, 4, 4).
            batch: the frame's measurements.
            ego_speed_mps: ego speed [m/s] at the frame time.
            priority: (T,) integer priority per track, higher is assigned first; all equal
                when omitted.
        """
        n_tracks = state.shape[0]
        empty = np.zeros(0, dtype=np.intp)
        if n_tracks == 0 or batch.n == 0:
            return Association(empty, empty, 0)
        rows: list[IntArray] = []
        cols: list[IntArray] = []
        costs: list[FloatArray] = []
        for group in batch.groups():
            if group.size == 0:
                continue
            r, c, cost = self._gate_group(state, covariance, group, ego_speed_mps)
            rows.append(r)
            cols.append(c)
            costs.append(cost)
        if not rows:
            return Association(empty, empty, 0)
        row = np.concatenate(rows)
        col = np.concatenate(cols)
        cost = np.concatenate(costs)
        n_gated = int(row.shape[0])
        if n_gated == 0:
            return Association(empty, empty, 0)
        if priority is None:
            levels = [None]
        else:
            prio = np.asarray(priority)
            levels = sorted(set(prio[row].tolist()), reverse=True)
        t_parts: list[IntArray] = []
        m_parts: list[IntArray] = []
        taken = np.zeros(batch.n, dtype=bool)
        for level in levels:
            sel = ~taken[col] if level is None else (prio[row] == level) & ~taken[col]
            if not np.any(sel):
                continue
            t_idx, m_idx = _solve(row[sel], col[sel], cost[sel])
            taken[m_idx] = True
            t_parts.append(t_idx)
            m_parts.append(m_idx)
        t_all = np.concatenate(t_parts) if t_parts else empty
        m_all = np.concatenate(m_parts) if m_parts else empty
        order = np.argsort(t_all, kind="stable")
        return Association(t_all[order], m_all[order], n_gated)

    def _gate_group(
        self,
        state: FloatArray,
        covariance: FloatArray,
        group: MeasurementGroup,
        ego_speed_mps: float,
    ) -> tuple[IntArray, IntArray, FloatArray]:
        """Gated pairs of one measurement kind: (track rows, batch indices, costs)."""
        pm = self._ekf.predict_measurements(state, covariance, ego_speed_mps, group.with_angle)
        gamma = self._gate[group.z.shape[1]]
        # y[i, j] = z_j - z_hat_i, shape (T, K, m)
        y = self._ekf.residual(group.z[None, :, :], pm.z_hat[:, None, :], group.with_angle)
        s_diag = (
            np.diagonal(pm.hph, axis1=1, axis2=2)[:, None, :]
            + np.diagonal(group.covariance, axis1=1, axis2=2)[None, :, :]
        )
        candidate = np.all(y * y <= gamma * s_diag, axis=2)
        ti, mj = np.nonzero(candidate)
        if ti.shape[0] == 0:
            empty = np.zeros(0, dtype=np.intp)
            return empty, empty, np.zeros(0)
        s = pm.hph[ti] + group.covariance[mj]
        yc = y[ti, mj]
        d2 = np.einsum("ki,ki->k", yc, np.linalg.solve(s, yc[..., None])[..., 0])
        _, logdet = np.linalg.slogdet(s)
        inside = d2 <= gamma
        return ti[inside], group.index[mj[inside]], (d2 + logdet)[inside]


def _solve(row: IntArray, col: IntArray, cost: FloatArray) -> tuple[IntArray, IntArray]:
    """Maximum-cardinality, then minimum-cost assignment over the listed pairs only."""
    # Solve only over the tracks and measurements that have at least one listed pair.
    used_rows, row_k = np.unique(row, return_inverse=True)
    used_cols, col_k = np.unique(col, return_inverse=True)
    n = min(used_rows.shape[0], used_cols.shape[0])
    spread = float(cost.max() - cost.min())
    # Any assignment with one more listed pair is cheaper than any with one fewer.
    forbidden = (n + 1) * (spread + 1.0) + abs(float(cost.max()))
    matrix = np.full((used_rows.shape[0], used_cols.shape[0]), forbidden)
    allowed = np.zeros(matrix.shape, dtype=bool)
    matrix[row_k, col_k] = cost
    allowed[row_k, col_k] = True
    r_sol, c_sol = linear_sum_assignment(matrix)
    keep = allowed[r_sol, c_sol]
    return used_rows[r_sol[keep]], used_cols[c_sol[keep]]

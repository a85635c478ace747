"""The float arrays' layouts: each declared once (``ftc_observers.state.Layout``), the named
offsets derived from it.

The literal offsets below are the ones the modules held by hand before their layouts were
declared: the derived offsets must equal them for the paper preset's 3 joints and for a
7-joint arm (compiled kernels, the record's columns and the bags' readers all index by them),
and every declaration must tile its array with no gap and no overlap.
"""

import pytest

from ftc_analysis import closed_loop as cl
from ftc_observers import diagnosis as dg
from ftc_observers import eso as es
from ftc_observers import pipeline as obs
from ftc_observers import super_twisting as st
from ftc_observers.state import PER_JOINT, Layout, at

#: {module: {constant: (offset for n = 3, offset for n = 7)}}, and each array's length.
LITERAL = {
    obs: {
        # observer_step's output array (the Estimate's fields)
        "O_X1": (0, 0), "O_X2": (3, 7), "O_DELTA": (6, 14), "O_FAULT": (9, 21),
        "O_ZEQ": (12, 28), "O_STATUS": (15, 35), "O_ONSET": (18, 42), "O_LEARNING": (21, 49),
        "O_THR": (22, 50), "O_TORQUE": (25, 57), "O_ASTATUS": (28, 64), "O_AONSET": (31, 71),
        # its configuration array
        "C_TICK": (0, 0), "C_ROBUST": (1, 1), "C_IMPLICIT": (2, 2), "C_ALPHA": (3, 3),
        "C_LAMBDA": (4, 4), "C_FILTER": (5, 5), "C_LEARN_START": (6, 6),
        "C_LEARN_DURATION": (7, 7), "C_STOP_ON_FAULT": (8, 8), "C_DIAG": (9, 9),
        "C_RZ": (14, 14), "C_RPERSISTENCE": (15, 15), "C_RSTARTUP": (16, 16),
        "C_ESO_LEAD": (17, 17), "C_RSLOW_C": (18, 18), "C_RSIGMA": (19, 19),
        "C_RBOUND": (22, 26), "C_RSLOW_SIGMA": (25, 33),
        # its state array
        "P_T0": (0, 0), "P_T": (1, 1), "P_LEARNING": (2, 2), "P_STOPPED": (3, 3),
        "P_TRAINED": (4, 4), "P_VNN": (5, 5),
        # its scratch rows (each row n values)
        "W_DELTA": (0, 0), "W_FAULT": (1, 1), "W_ERR": (2, 2), "W_TORQUE": (3, 3),
        "W_YPREV": (4, 4), "W_PART": (5, 5), "WORK_ROWS": (7, 7),
    },
    dg: {
        "PHASE": (0, 0), "ARMED_TIME": (1, 1), "AUX": (2, 2), "THR": (3, 3),
        "STATUS": (6, 10), "ONSET": (9, 17), "FLAG": (12, 24), "RUN": (15, 31),
        "MARK": (18, 38), "PEAK": (21, 45),
        "A_THR": (21, 45), "A_STATUS": (24, 52), "A_ONSET": (27, 59), "A_FLAG": (30, 66),
        "A_RUN": (33, 73), "A_MARK": (36, 80), "TORQUE": (39, 87), "SLOW": (42, 94),
        "S_THR": (45, 101), "S_RUN": (48, 108), "S_MARK": (51, 115), "SA_THR": (54, 122),
        "SA_RUN": (57, 129), "SA_MARK": (60, 136),
    },
    st: {"Y": (0, 0), "X1": (3, 7), "X2": (6, 14), "Z_EQ": (9, 21), "Z_BAR": (12, 28)},
    es: {"Y": (0, 0), "X1": (3, 7), "X2": (6, 14), "D": (9, 21), "D1": (12, 28)},
    cl: {
        "Q": (0, 0), "QD": (3, 7), "Y": (6, 14), "X1": (9, 21), "X2": (12, 28),
        "DELTA_HAT": (15, 35), "DELTA": (18, 42), "FAULT_HAT": (21, 49), "Z_EQ": (24, 56),
        "FAULT": (27, 63), "TAU": (30, 70), "SATURATED": (33, 77), "Q_REF": (36, 84),
        "QD_REF": (39, 91), "QDD_REF": (42, 98), "STATUS": (45, 105),
        "TORQUE_FAULT_HAT": (48, 112), "ACTUATOR_STATUS": (51, 119), "LEARNING": (54, 126),
    },
}  # fmt: skip
#: (array length for n = 3, for n = 7)
SIZES = {
    "config": (obs.config_size, (28, 40)),
    "pstate": (obs.pstate_size, (8, 12)),
    "out": (obs.out_size, (34, 78)),
    "calibrated": (dg.calibrated_size, (24, 52)),
    "noise_model": (dg.noise_model_size, (63, 143)),
    "sto": (st.state_size, (15, 35)),
    "eso": (es.state_size, (15, 35)),
    "record": (cl.columns, (55, 127)),
}
LAYOUTS = {
    "config": obs.CONFIG_LAYOUT,
    "pstate": obs.PSTATE_LAYOUT,
    "out": obs.OUT_LAYOUT,
    "work": obs.WORK_LAYOUT,
    "calibrated": dg.CALIBRATED_LAYOUT,
    "noise_model": dg.NOISE_MODEL_LAYOUT,
    "sto": st.LAYOUT,
    "eso": es.LAYOUT,
    "record": cl.RECORD,
}


def _offset(value, n: int) -> int:
    """A named offset for n joints: an offset pair (state.at) or a plain index."""
    return at(value, n) if isinstance(value, tuple) else value


@pytest.mark.parametrize("module", LITERAL, ids=lambda m: m.__name__)
@pytest.mark.parametrize("n", (3, 7))
def test_derived_offsets_equal_the_hand_written_ones(module, n):
    k = (3, 7).index(n)
    got = {name: _offset(getattr(module, name), n) for name in LITERAL[module]}
    assert got == {name: v[k] for name, v in LITERAL[module].items()}


@pytest.mark.parametrize("name", SIZES)
def test_array_lengths_equal_the_hand_written_ones(name):
    size, want = SIZES[name]
    assert (size(3), size(7)) == want


@pytest.mark.parametrize("name", LAYOUTS)
@pytest.mark.parametrize("n", (1, 3, 7))
def test_a_declaration_tiles_its_array_without_gaps_or_overlaps(name, n):
    layout = LAYOUTS[name]
    spans = layout.spans(n)
    assert [s[0] for s in spans] == list(layout.names)
    end = 0
    for _, start, stop in spans:
        assert start == end and stop > start
        end = stop
    assert end == layout.size_for(n)


def test_a_layout_refuses_a_repeated_name_or_a_bad_width():
    with pytest.raises(ValueError, match="twice"):
        Layout(("a", 1), ("a", PER_JOINT))
    for width in (0, -1, 1.5, "two"):
        with pytest.raises(ValueError, match="width"):
            Layout(("a", width))


def test_a_scalar_offset_is_a_plain_index_only_before_every_per_joint_quantity():
    layout = Layout(("a", 1), ("b", 2), ("v", PER_JOINT), ("c", 1))
    assert (layout.scalar("a"), layout.scalar("b")) == (0, 1)
    with pytest.raises(ValueError, match="per-joint"):
        layout.scalar("c")
    assert layout.offset("c") == (1, 3) and layout.size_for(4) == 8

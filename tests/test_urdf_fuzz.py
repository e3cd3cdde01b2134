"""Fuzzing load_robot: only FieldplanError subclasses escape, only FieldplanWarnings are issued,
and cyclic or long chains terminate."""

from __future__ import annotations

import re
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fieldplan.errors import FieldplanError, FieldplanWarning
from fieldplan.robot.model import RobotModel
from fieldplan.robot.urdf import load_robot

SEED = """<?xml version="1.0"?>
<robot name="fuzz">
  <link name="base">
    <visual><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><box size="0.2 0.2 0.2"/></geometry></visual>
    <collision><geometry><cylinder radius="0.1" length="0.3"/></geometry></collision>
  </link>
  <link name="l1"><collision><origin xyz="0 0 0.2"/><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="l2"><collision><geometry><mesh filename="package://nope/m.stl" scale="1 1 1"/></geometry></collision></link>
  <link name="l3"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="1"/>
  </joint>
  <joint name="j2" type="prismatic">
    <parent link="l1"/><child link="l2"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.1" effort="10" velocity="1"/>
  </joint>
  <joint name="j3" type="continuous">
    <parent link="l2"/><child link="l3"/>
    <mimic joint="j1" multiplier="2" offset="0.1"/>
  </joint>
</robot>
"""

ATTR_RE = re.compile(r'="[^"]*"')
ATTR_SPANS = [m.span() for m in ATTR_RE.finditer(SEED)]

VALUES = st.one_of(
    st.sampled_from(
        [
            "nan",
            "-nan",
            "inf",
            "-inf",
            "1e999",
            "-1",
            "0",
            "1e308",
            "-1e308",
            "",
            " ",
            "1 2",
            "1 2 3 4",
            "0 0 0",
            "base",
            "l1",
            "l3",
            "j1",
            "j3",
            "fixed",
            "floating",
            "planar",
            "revolute",
            "&amp;",
            "&lol;",
            "package://",
            "package:///x",
            "http://example.com/m.stl",
            "file:///dev/null",
            "../../../etc/passwd",
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=12),
    st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=4).map(lambda v: " ".join(map(str, v))),
)


@st.composite
def mutated(draw) -> str:
    text = SEED
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["delete", "insert", "swap", "attr", "dup"]))
        n = len(text)
        if kind == "attr":
            spans = [m.span() for m in ATTR_RE.finditer(text)] or ATTR_SPANS
            a, b = draw(st.sampled_from(spans))
            if b > len(text):
                continue
            value = draw(VALUES).replace('"', "'")
            text = text[:a] + f'="{value}"' + text[b:]
        elif kind == "delete":
            i = draw(st.integers(0, n - 1))
            k = draw(st.integers(1, 40))
            text = text[:i] + text[i + k :]
        elif kind == "insert":
            i = draw(st.integers(0, n))
            text = (
                text[:i]
                + draw(
                    st.text(max_size=10)
                    | st.sampled_from(["<", ">", "/>", "<link name='x'/>", "<!DOCTYPE", "&"])
                )
                + text[i:]
            )
        elif kind == "swap":
            i, j = sorted((draw(st.integers(0, n - 1)), draw(st.integers(0, n - 1))))
            if i != j:
                text = text[:i] + text[j] + text[i + 1 : j] + text[i] + text[j + 1 :]
        else:  # duplicate a random slice somewhere else
            i = draw(st.integers(0, n - 1))
            chunk = text[i : i + draw(st.integers(1, 120))]
            k = draw(st.integers(0, n))
            text = text[:k] + chunk + text[k:]
    return text


def _check(source, **kw) -> None:
    """load_robot returns a model or raises a FieldplanError; its warnings are FieldplanWarnings."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = load_robot(source, **kw)
        except FieldplanError:
            result = None
    assert result is None or isinstance(result, RobotModel)
    assert all(issubclass(w.category, FieldplanWarning) for w in caught), [str(w.message) for w in caught]


def test_seed_is_valid():
    r = load_robot(SEED, resolve_meshes=False)
    assert r.n_dof == 2 and r.joint["j3"].mimic.joint == "j1"


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated(), st.booleans())
def test_mutated_urdf_raises_only_fieldplan_errors(text, strict):
    _check(text, strict=strict, resolve_meshes=False)
    _check(text.encode("utf-8", "surrogatepass"), strict=strict)


@st.composite
def attribute_mutated(draw) -> str:
    """Well-formed documents whose attribute values are replaced (reaches validation, not just parsing)."""
    spans = draw(st.lists(st.sampled_from(ATTR_SPANS), min_size=1, max_size=3, unique=True))
    text = SEED
    for a, b in sorted(spans, reverse=True):
        value = draw(VALUES).replace('"', "'").replace("<", "").replace("&", "")
        text = text[:a] + f'="{value}"' + text[b:]
    return text


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(attribute_mutated(), st.booleans())
def test_attribute_mutations_raise_only_fieldplan_errors(text, strict):
    _check(text, strict=strict, resolve_meshes=strict)


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=300) | st.binary(max_size=300))
def test_random_input_raises_only_fieldplan_errors(data):
    if isinstance(data, str) and not data.lstrip().startswith("<"):
        data = "<" + data  # keep it XML text rather than a (random) file path
    if isinstance(data, bytes) and not data.lstrip().startswith(b"<"):
        data = b"<" + data
    _check(data)


@pytest.mark.parametrize("n", [3, 200])
def test_long_cycles_terminate(n):
    links = "".join(f'<link name="l{i}"/>' for i in range(n))
    joints = "".join(
        f'<joint name="j{i}" type="fixed"><parent link="l{i}"/><child link="l{(i + 1) % n}"/></joint>'
        for i in range(n)
    )
    with pytest.raises(FieldplanError, match="cycle"):
        load_robot(f'<robot name="c">{links}{joints}</robot>')


def test_long_mimic_chain_terminates():
    n = 300
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<limit lower="-1" upper="1"/>' + (f'<mimic joint="j{i - 1}"/>' if i else "") + "</joint>"
        for i in range(n)
    )
    r = load_robot(f'<robot name="c">{links}{joints}</robot>')
    assert r.joint[f"j{n - 1}"].mimic.joint == "j0" and r.n_dof == 1

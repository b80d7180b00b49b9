"""Controller programs: read their targets, compensate them, write them back byte for byte.

A program is kept as its text; a dialect module (:mod:`.rapid`, :mod:`.krl`,
:mod:`.urscript`) finds the literal targets in it and the character span of every number
it may rewrite.  Writing replaces those spans only, so comments, layout, line ends,
encoding and every other byte stay as they were.

Targets are read into the model's units and frame: joint targets as ``(n,)`` rad, Cartesian
targets as ``(4, 4)`` TCP poses in mm in the robot base frame (the controller's frame, no
work object or user frame applied) for the calibration's tool.  Joint values are taken in
the model's joint convention (the joint zero and sign of the robot description).

Compensation (:func:`compensate_program`)
    * joint targets -> compensated joints that put the real TCP where the nominal model put it;
    * Cartesian targets -> corrected Cartesian targets: the controller's nominal IK of the
      corrected target lands the real TCP on the original one.  The configuration of each
      Cartesian target is the nominal branch nearest the joints of the target before it in
      the file (the first: nearest the seed, default the first joint target, else the zero
      joints), as a controller moving along the program would choose; configuration data
      in the file (ABB ``cf1, cf4, cf6``, KUKA ``T``) is updated only where a compensated
      joint crosses a quadrant (ABB) or changes sign (KUKA).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robocal.errors import InputError
from robocal.input_files import read_input_bytes

MAX_BYTES = 50 * 1024 * 1024

#: a literal number as the three languages write them
NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


@dataclass(frozen=True, eq=False)
class ProgramTarget:
    """One literal target of a program.

    Attributes
    ----------
    name : str -- declared name (``p10``, ``XP1``, ``Waypoint_1_p``) or ``movel@line``
    kind : ``"joints"`` or ``"pose"``
    line : int -- 1-based line where the value starts
    value : (n,) rad for joints, (4, 4) mm TCP pose in the base frame for poses
    fields : dict of field name -> (start, end) character span of its number in the text
    meta : dict -- dialect data (configuration, the original number texts, ...)
    """

    name: str
    kind: str
    line: int
    value: np.ndarray
    fields: dict
    meta: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Program:
    """A controller program and its literal targets, in file order."""

    path: str
    dialect: str
    text: str
    targets: tuple

    def field_text(self, target: ProgramTarget, name: str) -> str:
        start, end = target.fields[name]
        return self.text[start:end]


def line_of(text: str, pos: int) -> int:
    """1-based line of character ``pos``."""
    return text.count("\n", 0, pos) + 1


def mask(text: str, comment: str, quotes: str = '"') -> str:
    """``text`` with comments and string literals blanked (same length, newlines kept).

    ``comment`` starts a comment that runs to the end of the line; ``quotes`` delimit strings
    (a doubled quote inside a string is an escaped quote).
    """
    out = list(text)
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch == comment:
            j = text.find("\n", i)
            j = n if j < 0 else j
            out[i:j] = " " * (j - i)
            i = j
        elif ch in quotes:
            j = i + 1
            while j < n and text[j] != "\n":
                if text[j] == ch:
                    if j + 1 < n and text[j + 1] == ch:
                        j += 2
                        continue
                    break
                j += 1
            out[i + 1:j] = " " * (j - i - 1)
            i = j + 1
        else:
            i += 1
    return "".join(out)


def format_number(value: float, original: str, decimals: int) -> str:
    """Fixed-point text of ``value`` with at least ``decimals`` decimals, more if ``original`` had more."""
    m = re.fullmatch(r"[+-]?\d*\.(\d+)", original.strip())
    if m:
        decimals = max(decimals, len(m.group(1)))
    text = f"{value:.{decimals}f}"
    if float(text) == 0.0:
        text = f"{0.0:.{decimals}f}"  # never "-0.000"
    return text


# ------------------------------------------------------------------------- dialects
def _dialects() -> dict:
    from robocal.compensate import krl, rapid, urscript

    return {m.DIALECT: m for m in (rapid, krl, urscript)}


def dialect_of(path: str | Path, dialect: str | None = None) -> str:
    """The dialect named, or the one the file extension says."""
    dialects = _dialects()
    if dialect:
        if dialect not in dialects:
            raise InputError(f"unknown program dialect {dialect!r} (known: {', '.join(sorted(dialects))})")
        return dialect
    suffix = Path(path).suffix.lower()
    for name, module in dialects.items():
        if suffix in module.EXTENSIONS:
            return name
    known = ", ".join(f"{e} ({n})" for n, m in dialects.items() for e in m.EXTENSIONS)
    raise InputError(f"unknown program type {suffix or '(no extension)'!r}; use --dialect or one of {known}", str(path))


def read_text_exactly(path: str | Path) -> str:
    """The text of a file, decoded so that encoding it again gives the same bytes."""
    raw = read_input_bytes(path, "a program file", MAX_BYTES)
    # undecodable bytes (Latin-1 comments in old controller files) survive as surrogates
    return raw.decode("utf-8", errors="surrogateescape")


def read_program(path: str | Path, n_joints: int = 6, dialect: str | None = None) -> Program:
    """Read a RAPID module, a KRL .dat file or a URScript file and find its literal targets."""
    name = dialect_of(path, dialect)
    text = read_text_exactly(path)
    targets = _dialects()[name].parse(text, str(path), n_joints)
    return Program(str(path), name, text, tuple(targets))


def render_program(program: Program, replacements: dict) -> bytes:
    """The program's bytes with ``replacements`` (target index -> {field: text}) applied."""
    edits = []
    for k, fields in replacements.items():
        target = program.targets[k]
        for name, text in fields.items():
            start, end = target.fields[name]
            edits.append((start, end, text))
    edits.sort()
    out, pos = [], 0
    for start, end, text in edits:
        if start < pos:
            raise ValueError("overlapping edits")
        out += [program.text[pos:start], text]
        pos = end
    out.append(program.text[pos:])
    return "".join(out).encode("utf-8", errors="surrogateescape")


# --------------------------------------------------------------------- compensation
@dataclass(frozen=True, eq=False)
class ProgramCompensation:
    """The compensated program and what happened to each target (arrays in target order).

    ``q_nominal`` are the nominal joints (given, or the chosen nominal branch), ``q`` the
    compensated joints, ``cartesian`` the corrected TCP poses (base frame, nominal model),
    ``status`` ``"ok"`` or the problem; ``data`` the new program bytes (failed targets
    are left as they were); ``near_singularity`` marks targets within the margin of a
    singularity (kept when their correction is small).
    """

    program: Program
    q_nominal: np.ndarray
    q: np.ndarray
    cartesian: np.ndarray
    status: np.ndarray
    position_error: np.ndarray
    data: bytes
    near_singularity: np.ndarray | None = None

    @property
    def ok(self) -> np.ndarray:
        return self.status == "ok"


def _nominal_branches(controller, poses: np.ndarray, order_kinds: list, joint_values: dict, start):
    """Nominal joints of the pose targets, each on the branch nearest the previous target's joints."""
    from robocal.kinematics.ik import arm_structure, nominal_ik, nominal_ik_all, wrap_to_limits

    n = controller.n_joints
    structure = arm_structure(controller)
    q_all = valid = None
    if structure is not None and len(poses):
        q_all, valid = nominal_ik_all(controller, poses)
    ref = np.asarray(start, dtype=float)
    out = np.zeros((len(poses), n))
    pose_k = 0
    # a sequential choice: each target's branch depends on the previous one (programs are short)
    for k, kind in enumerate(order_kinds):
        if kind == "joints":
            ref = joint_values[k]
            continue
        if q_all is not None:
            cand, inside = wrap_to_limits(q_all[pose_k], controller.limits, ref[None])
            ok = valid[pose_k] & inside.all(axis=1)
            dist = np.sum((cand - ref) ** 2, axis=1)
            q = cand[np.argmin(np.where(ok, dist, dist + 1e9))]
            if not structure.exact:
                q, _ = nominal_ik(controller, poses[pose_k][None], q[None])
                q = q[0]
        else:
            q, _ = nominal_ik(controller, poses[pose_k][None], ref[None])
            q = q[0]
        out[pose_k] = q
        ref = q
        pose_k += 1
    return out


def compensate_program(
    identified,
    nominal,
    program: Program,
    q_start=None,
    margin: float | None = None,
    check_singularity: bool = True,
) -> ProgramCompensation:
    """Compensate every literal target of ``program`` (see the module notes).

    Parameters
    ----------
    identified, nominal : Robot -- the calibration's identified and nominal robots
    program : Program
    q_start : (n,) rad, optional -- reference for the first Cartesian target's branch
    margin : rad, singularity proximity that fails a target (default 1 deg)
    check_singularity : fail targets near a singularity

    Returns
    -------
    ProgramCompensation
    """
    from robocal.compensate.core import controller_model, row_status
    from robocal.kinematics.forward import forward_kinematics
    from robocal.kinematics.ik import SINGULARITY_MARGIN, accurate_ik, reference_joints

    margin = SINGULARITY_MARGIN if margin is None else margin
    controller = controller_model(nominal)
    local = identified.in_base_frame()
    n = controller.n_joints
    targets = program.targets
    kinds = [t.kind for t in targets]
    joints_at = {k: np.asarray(t.value, dtype=float) for k, t in enumerate(targets) if t.kind == "joints"}
    pose_index = [k for k, t in enumerate(targets) if t.kind == "pose"]
    if q_start is None:
        q_start = next(iter(joints_at.values()), reference_joints(controller, None, 1)[0])
    poses = np.array([targets[k].value for k in pose_index]).reshape(-1, 4, 4)

    q_nominal = np.zeros((len(targets), n))
    intended = np.zeros((len(targets), 4, 4))
    for k, q in joints_at.items():
        q_nominal[k] = q
    if joints_at:
        keys = list(joints_at)
        intended[keys] = forward_kinematics(controller, q_nominal[keys])
    if pose_index:
        q_nominal[pose_index] = _nominal_branches(controller, poses, kinds, joints_at, q_start)
        intended[pose_index] = poses
    if not targets:
        empty = np.zeros((0, n))
        return ProgramCompensation(program, empty, empty, np.zeros((0, 4, 4)), np.zeros(0, dtype=object),
                                   np.zeros(0), program.text.encode("utf-8", errors="surrogateescape"))
    q, report = accurate_ik(local, intended, q_nominal, margin=margin)
    cartesian = forward_kinematics(controller, q)
    status = row_status(local, q, report, check_singularity, q_nominal)
    module = _dialects()[program.dialect]
    replacements = {}
    for k, target in enumerate(targets):
        if status[k] != "ok":
            continue
        new_value = q[k] if target.kind == "joints" else cartesian[k]
        replacements[k] = module.format_target(program, target, new_value, q_nominal[k], q[k])
    data = render_program(program, replacements)
    return ProgramCompensation(program, q_nominal, q, cartesian, status, report.position_error, data,
                               report.singularity != "")

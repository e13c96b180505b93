#!/usr/bin/env python3
"""CDR / schema / type-hash oracle for the `ste-msgs` crate, built on `rosbags` (Humble type store).

Checks (from `tests/msgs_cdr.rs`): `ste_msgs::to_cdr`, `ste_msgs::from_cdr`, `ste_msgs::schema`,
`ste_msgs::type_hash`.

Protocol: one JSON request per line on stdin, one JSON response per line on stdout, in order.
JSON here is Python's dialect: NaN, Infinity and -Infinity are literals. Requests (`op`):

- `decode` {type, cdr: hex, expected: value}: rosbags decodes our bytes; the result is compared
  field by field with `expected` (our value; NaN equals NaN, floats compared exactly, float32
  values given as the exact float64 of the float32, ROS `byte` compared modulo 256 because rosbags
  reads it as int8). -> {ok, error?}
- `generate` {type, seed, count}: random instances (empty and long sequences, NaN/inf, non-ASCII
  strings) serialized by rosbags. The values are kept under their index. -> {cdrs: [hex, ...]}
- `check` {type, index, value}: compare our decoding of generated instance `index` with it. -> {ok, error?}
- `hash` {type}: rosbags' `hash_rihs01`. -> {hash}
- `mcap_schemas` {path}: the schemas (name, encoding, text) an MCAP file holds, read with `mcap`.
  -> {schemas: [{name, encoding, data}]}
- `schema` {type, schema}: register our ros2msg schema text with `get_types_from_msg` and compare
  every type it defines with the reference field layout. -> {ok, error?, types: [...]}

The reference store is rosbags' ROS2_HUMBLE plus the project's ste_vln_msgs, registered from
`msgs/msg/ste_vln_msgs/*.msg` (argv[1] is the repository root).
"""

from __future__ import annotations

import json
import math
import random
import sys
from pathlib import Path

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

FLOATS = {'float32', 'float64'}
INT_RANGES = {
    'int8': (-(2**7), 2**7 - 1),
    'uint8': (0, 2**8 - 1),
    'byte': (-(2**7), 2**7 - 1),
    'char': (0, 2**8 - 1),
    'int16': (-(2**15), 2**15 - 1),
    'uint16': (0, 2**16 - 1),
    'int32': (-(2**31), 2**31 - 1),
    'uint32': (0, 2**32 - 1),
    'int64': (-(2**63), 2**63 - 1),
    'uint64': (0, 2**64 - 1),
}
NP_DTYPES = {
    'bool': np.bool_, 'int8': np.int8, 'uint8': np.uint8, 'byte': np.int8, 'char': np.uint8,
    'int16': np.int16, 'uint16': np.uint16, 'int32': np.int32, 'uint32': np.uint32,
    'int64': np.int64, 'uint64': np.uint64, 'float32': np.float32, 'float64': np.float64,
}
CHARS = 'abzAZ09 _/"\\\n\téßüλЖ中文🤖😀€°'


def make_store(root: Path):
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for path in sorted((root / 'msgs/msg/ste_vln_msgs').glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'ste_vln_msgs/msg/{path.stem}'))
    store.register(types)
    return store


class Mismatch(Exception):
    pass


def compare(store, desc, got, exp, path):
    """Compare a rosbags value `got` with a JSON value `exp` of field description `desc`."""
    kind, arg = desc
    if kind == Nodetype.BASE:
        name = arg[0]
        if name in FLOATS:
            g, e = float(got), float(exp)
            if math.isnan(g) and math.isnan(e):
                return
            if g != e or math.copysign(1, g) != math.copysign(1, e):
                raise Mismatch(f'{path}: {g!r} != {e!r}')
        elif name == 'string':
            if got != exp:
                raise Mismatch(f'{path}: {got!r} != {exp!r}')
        elif name == 'bool':
            if bool(got) != bool(exp):
                raise Mismatch(f'{path}: {got!r} != {exp!r}')
        else:
            g, e = int(got), int(exp)
            if name in ('byte', 'char'):
                g, e = g & 0xFF, e & 0xFF
            if g != e:
                raise Mismatch(f'{path}: {g!r} != {e!r}')
    elif kind == Nodetype.NAME:
        compare_struct(store, arg, got, exp, path)
    else:
        sub, count = arg
        if isinstance(exp, (bytes, bytearray)):
            exp = list(exp)
        got = list(got)
        if len(got) != len(exp):
            raise Mismatch(f'{path}: length {len(got)} != {len(exp)}')
        if kind == Nodetype.ARRAY and len(got) != count:
            raise Mismatch(f'{path}: fixed array of {len(got)}, want {count}')
        for i, (g, e) in enumerate(zip(got, exp)):
            compare(store, sub, g, e, f'{path}[{i}]')


def compare_struct(store, typename, got, exp, path):
    if not isinstance(exp, dict):
        raise Mismatch(f'{path}: expected an object for {typename}, got {exp!r}')
    fields = store.fielddefs[typename][1]
    names = [n for n, _ in fields]
    if sorted(names) != sorted(exp.keys()):
        raise Mismatch(f'{path}: fields {names} != {list(exp.keys())}')
    for name, desc in fields:
        compare(store, desc, getattr(got, name), exp[name], f'{path}.{name}')


def rand_float(rng, name):
    r = rng.random()
    if r < 0.06:
        return math.nan
    if r < 0.12:
        return math.inf
    if r < 0.18:
        return -math.inf
    if r < 0.22:
        return -0.0
    if name == 'float32':
        return float(np.float32(rng.uniform(-1e6, 1e6)))
    return rng.choice([rng.uniform(-1e9, 1e9), rng.uniform(-1, 1), 1e-310, 1.7e308])


def rand_len(rng, top):
    r = rng.random()
    if r < 0.3:
        return 0
    if r < 0.4 and top:
        return rng.randint(100, 2000)
    return rng.randint(1, 4)


def rand_base(rng, name):
    if name in FLOATS:
        return rand_float(rng, name)
    if name == 'string':
        return ''.join(rng.choice(CHARS) for _ in range(rng.choice([0, rng.randint(1, 40)])))
    if name == 'bool':
        return rng.random() < 0.5
    lo, hi = INT_RANGES[name]
    return rng.choice([lo, hi, 0, rng.randint(lo, hi)])


def rand_value(store, rng, desc, top):
    kind, arg = desc
    if kind == Nodetype.BASE:
        return rand_base(rng, arg[0])
    if kind == Nodetype.NAME:
        return rand_struct(store, rng, arg, top)
    sub, count = arg
    n = count if kind == Nodetype.ARRAY else rand_len(rng, top)
    if sub[0] == Nodetype.BASE and sub[1][0] != 'string':
        return np.array([rand_base(rng, sub[1][0]) for _ in range(n)], dtype=NP_DTYPES[sub[1][0]])
    return [rand_value(store, rng, sub, False) for _ in range(n)]


def rand_struct(store, rng, typename, top=True):
    cls = store.types[typename]
    kwargs = {name: rand_value(store, rng, desc, top) for name, desc in store.fielddefs[typename][1]}
    return cls(**kwargs)


DUMMY = 'structure_needs_at_least_one_member'


def layout(fields):
    """Field layout: names and descriptions (rosidl's dummy member of empty structs dropped)."""
    return [(n, repr(d)) for n, d in fields if n != DUMMY]


def main():
    root = Path(sys.argv[1])
    store = make_store(root)
    generated = {}
    for line in sys.stdin:
        req = json.loads(line)
        op = req['op']
        typ = req.get('type')
        try:
            if op == 'decode':
                msg = store.deserialize_cdr(bytes.fromhex(req['cdr']), typ)
                compare_struct(store, typ, msg, req['expected'], typ)
                resp = {'ok': True}
            elif op == 'generate':
                rng = random.Random(req['seed'])
                cdrs = []
                for i in range(req['count']):
                    msg = rand_struct(store, rng, typ)
                    generated[(typ, i)] = msg
                    cdrs.append(store.serialize_cdr(msg, typ).hex())
                resp = {'cdrs': cdrs}
            elif op == 'check':
                compare_struct(store, typ, generated[(typ, req['index'])], req['value'], typ)
                resp = {'ok': True}
            elif op == 'mcap_schemas':
                from mcap.reader import make_reader

                with open(req['path'], 'rb') as f:
                    summary = make_reader(f).get_summary()
                schemas = [] if summary is None else summary.schemas.values()
                resp = {
                    'schemas': [
                        {'name': s.name, 'encoding': s.encoding, 'data': s.data.decode()}
                        for s in schemas
                    ]
                }
            elif op == 'hash':
                resp = {'hash': store.hash_rihs01(typ)}
            elif op == 'schema':
                types = get_types_from_msg(req['schema'], typ)
                errors = []
                for name, (consts, fields) in types.items():
                    want = layout(store.fielddefs[name][1])
                    have = layout(fields)
                    if want != have:
                        errors.append(f'{name}: {have} != {want}')
                    want_c = sorted(store.fielddefs[name][0])
                    if sorted(consts) != want_c:
                        errors.append(f'{name} constants: {sorted(consts)} != {want_c}')
                resp = {'ok': not errors, 'error': '; '.join(errors), 'types': sorted(types)}
            else:
                resp = {'ok': False, 'error': f'unknown op {op!r}'}
        except Exception as exc:  # noqa: BLE001 - every failure goes back to the Rust test
            resp = {'ok': False, 'error': f'{type(exc).__name__}: {exc}'}
        sys.stdout.write(json.dumps(resp) + "\n")
        sys.stdout.flush()
    sys.stdout.flush()


if __name__ == '__main__':
    main()

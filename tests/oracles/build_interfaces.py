"""Builds importable rclpy interface packages from this repository's own interface text.

usage: .venv/bin/python tests/oracles/build_interfaces.py [--force]

`ste_vln_msgs` (msgs/msg/ste_vln_msgs/*.msg, msgs/action/ste_vln_msgs/*.action) and `nav2_msgs`
(msgs/action/nav2_msgs/NavigateToPose.action only: nav2_msgs has no Python registry package) are
not among the venv's ROS packages, so the oracles could not speak them. This script does what
`rosidl_generate_interfaces()` does in a colcon build, without CMake: it calls the rosidl
generators that the venv already holds (rosidl_adapter: .msg/.action -> .idl;
rosidl_generator_type_description: type hashes; rosidl_generator_c; rosidl_typesupport_c,
_fastrtps_c and _introspection_c; rosidl_generator_py) and compiles their output with gcc/g++,
then installs the result where the venv's own ROS wheels live:

  .venv/lib/lib<pkg>__rosidl_{generator_c,typesupport_c,typesupport_fastrtps_c,
                              typesupport_introspection_c,generator_py}.so
  .venv/lib/python3.X/site-packages/<pkg>/            (msg/, action/, <pkg>_s__<ts>.so)

so `import ste_vln_msgs.action, nav2_msgs.action` works in the venv as `import std_msgs.msg` does
(the venv's ros_wheels_bootstrapper puts .venv/lib on LD_LIBRARY_PATH, which the type support
dispatch needs to find lib<pkg>__rosidl_typesupport_fastrtps_c.so).

Idempotent: a stamp (SHA-256 of the interface files, this script and the Python version) in the
build directory .venv/ste_interfaces/ skips the work when nothing changed. Prints what it did.
"""
import contextlib
import fcntl
import hashlib
import io
import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
import time
from concurrent.futures import ThreadPoolExecutor

ROOT = pathlib.Path(__file__).resolve().parents[2]
VENV = pathlib.Path(sys.prefix)
SITE = pathlib.Path(sysconfig.get_paths()["purelib"])
LIB = VENV / "lib"
SHARE = VENV / "share"
INCLUDE = VENV / "include"
BUILD = VENV / "ste_interfaces"

# package -> (interface files relative to the repository, dependency packages of the venv)
ACTION_DEPS = ["action_msgs", "unique_identifier_msgs", "service_msgs", "builtin_interfaces"]
PACKAGES = {
    "ste_vln_msgs": (
        sorted(str(p.relative_to(ROOT)) for p in (ROOT / "msgs/msg/ste_vln_msgs").glob("*.msg"))
        + sorted(str(p.relative_to(ROOT))
                 for p in (ROOT / "msgs/action/ste_vln_msgs").glob("*.action")),
        ["std_msgs", "geometry_msgs"] + ACTION_DEPS,
    ),
    "nav2_msgs": (
        ["msgs/action/nav2_msgs/NavigateToPose.action"],
        ["std_msgs", "geometry_msgs"] + ACTION_DEPS,
    ),
}
TYPESUPPORTS = ["rosidl_typesupport_fastrtps_c", "rosidl_typesupport_introspection_c"]


def stamp_of():
    h = hashlib.sha256()
    h.update(pathlib.Path(__file__).read_bytes())
    h.update(sys.version.encode())
    for pkg, (files, deps) in sorted(PACKAGES.items()):
        h.update(pkg.encode())
        for f in files:
            h.update(f.encode())
            h.update((ROOT / f).read_bytes())
        h.update(",".join(deps).encode())
    return h.hexdigest()


def installed(pkg):
    libs = [LIB / f"lib{pkg}__rosidl_{k}.so" for k in
            ("generator_c", "typesupport_c", "typesupport_fastrtps_c",
             "typesupport_introspection_c", "generator_py")]
    exts = [SITE / pkg / f"{pkg}_s__{ts}.so" for ts in ["rosidl_typesupport_c"] + TYPESUPPORTS]
    return all(p.is_file() for p in libs + exts)


def generate(pkg, files, deps, gen):
    """rosidl generators, in the order rosidl_generate_interfaces() runs them."""
    from rosidl_adapter import convert_to_idl
    from rosidl_generator_c.cli import GenerateC
    from rosidl_generator_py.cli import GeneratePython
    from rosidl_generator_type_description.cli import HashTypeDescription
    from rosidl_typesupport_c.cli import GenerateCTypesupport
    from rosidl_typesupport_fastrtps_c.cli import GenerateFastRTPSCTypesupport
    from rosidl_typesupport_introspection_c.cli import GenerateIntrospectionCTypesupport

    # the package's interface text laid out as a ROS package: <src>/{msg,action}/X.{msg,action}
    src = gen / "src" / pkg
    idl_root = gen / "idl" / pkg
    idl = []
    for f in files:
        p = ROOT / f
        sub = {".msg": "msg", ".action": "action"}[p.suffix]
        (src / sub).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(p, src / sub / p.name)
        out = convert_to_idl(src, pkg, pathlib.Path(sub) / p.name, idl_root)
        idl.append(f"{idl_root}:{pathlib.Path(out).relative_to(idl_root).as_posix()}")
    include_paths = [str(SHARE / d) for d in deps]
    hashes = HashTypeDescription("type_description").generate_type_hashes(
        pkg, idl, include_paths, output_path=gen / "type_description" / pkg)
    GenerateC("c").generate(pkg, idl, include_paths, gen / "c" / pkg,
                            type_description_files=[str(h) for h in hashes])
    GenerateCTypesupport("c", typesupport_implementations=TYPESUPPORTS).generate(
        pkg, idl, include_paths, gen / "typesupport_c" / pkg)
    GenerateFastRTPSCTypesupport("fastrtps_c").generate(
        pkg, idl, include_paths, gen / "fastrtps_c" / pkg)
    GenerateIntrospectionCTypesupport("introspection_c").generate(
        pkg, idl, include_paths, gen / "introspection_c" / pkg)
    GeneratePython("py", typesupport_implementations=["rosidl_typesupport_c"] + TYPESUPPORTS
                   ).generate(pkg, idl, include_paths, gen / "py" / pkg)


def sources(d, *exts):
    """Generated sources under `d`, less the translators' scratch copies in `tmp/`."""
    return sorted(str(p) for p in d.rglob("*")
                  if p.suffix in exts and "tmp" not in p.relative_to(d).parts)


def link(out, srcs, incs, libs, cxx=False, libdir=None):
    import numpy
    cc = os.environ.get("CXX", "g++") if cxx else os.environ.get("CC", "gcc")
    cmd = [cc, "-shared", "-fPIC", "-O0", "-w", "-o", str(out)]
    if cxx:
        cmd.append("-std=c++17")
    for i in incs + [sysconfig.get_paths()["include"], numpy.get_include()]:
        cmd += ["-I", str(i)]
    cmd += srcs
    cmd += ["-L", str(libdir or out.parent), "-L", str(LIB), f"-Wl,-rpath,{LIB}"]
    cmd += [f"-l{lib}" for lib in libs]
    subprocess.run(cmd, check=True)


def build(pkg, deps, gen, out):
    """Compile as the CMake targets of rosidl_generate_interfaces() would."""
    out.mkdir(parents=True, exist_ok=True)
    # the venv's headers, laid out as include/<pkg>/<pkg>/... (plus fastcdr's include/fastcdr)
    dep_inc = sorted(d for d in INCLUDE.iterdir() if d.is_dir()) + [INCLUDE]
    gen_c = [gen / "c"]
    dep_c = [f"{d}__rosidl_generator_c" for d in deps]
    base = ["rosidl_runtime_c", "rcutils"]
    name = lambda k: out / f"lib{pkg}__rosidl_{k}.so"  # noqa: E731
    link(name("generator_c"), sources(gen / "c" / pkg, ".c"), gen_c + dep_inc, dep_c + base)
    libs_c = [f"{pkg}__rosidl_generator_c"]

    def ts_fastrtps():
        link(name("typesupport_fastrtps_c"), sources(gen / "fastrtps_c" / pkg, ".cpp"),
             [gen / "fastrtps_c"] + gen_c + dep_inc,
             libs_c + [f"{d}__rosidl_typesupport_fastrtps_c" for d in deps] + dep_c
             + ["rosidl_typesupport_fastrtps_c", "rosidl_typesupport_fastrtps_cpp", "fastcdr",
                "rmw", "rosidl_dynamic_typesupport"] + base, cxx=True)

    def ts_introspection():
        link(name("typesupport_introspection_c"), sources(gen / "introspection_c" / pkg, ".c"),
             [gen / "introspection_c"] + gen_c + dep_inc,
             libs_c + [f"{d}__rosidl_typesupport_introspection_c" for d in deps] + dep_c
             + ["rosidl_typesupport_introspection_c"] + base)

    def ts_c():
        link(name("typesupport_c"), sources(gen / "typesupport_c" / pkg, ".cpp"),
             [gen / "typesupport_c"] + gen_c + dep_inc,
             libs_c + [f"{d}__rosidl_typesupport_c" for d in deps] + dep_c
             + ["rosidl_typesupport_c"] + base, cxx=True)

    with ThreadPoolExecutor(max_workers=3) as ex:
        for f in [ex.submit(ts_fastrtps), ex.submit(ts_introspection), ex.submit(ts_c)]:
            f.result()
    py = gen / "py" / pkg
    link(name("generator_py"), [s for s in sources(py, ".c") if ".ep." not in s],
         gen_c + dep_inc, libs_c + [f"{pkg}__rosidl_typesupport_c"]
         + [f"{d}__rosidl_generator_py" for d in deps] + dep_c + base)
    ext_dir = out / "python" / pkg
    ext_dir.mkdir(parents=True, exist_ok=True)
    for ts in ["rosidl_typesupport_c"] + TYPESUPPORTS:
        short = ts.replace("rosidl_", "")
        link(ext_dir / f"{pkg}_s__{ts}.so", [str(py / f"_{pkg}_s.ep.{ts}.c")], gen_c + dep_inc,
             [f"{pkg}__rosidl_generator_py", f"{pkg}__rosidl_{short}",
              f"{pkg}__rosidl_typesupport_c"] + libs_c
             + [f"{d}__rosidl_typesupport_c" for d in deps] + dep_c
             + ["rosidl_typesupport_c", "rmw"] + base, libdir=out)


def install(pkg, gen, out):
    """Copy into the venv, laid out as the venv's ROS wheels are."""
    for so in out.glob(f"lib{pkg}__*.so"):
        shutil.copyfile(so, LIB / so.name)
    dest = SITE / pkg
    if dest.exists():
        shutil.rmtree(dest)
    py = gen / "py" / pkg
    for p in py.rglob("*.py"):
        if "tmp" in p.relative_to(py).parts:
            continue
        (dest / p.relative_to(py)).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(p, dest / p.relative_to(py))
    (dest / "__init__.py").touch()
    for so in (out / "python" / pkg).glob("*.so"):
        shutil.copyfile(so, dest / so.name)
    # the interface text and type descriptions, where the ament index would look for them
    share = SHARE / pkg
    for sub in ("msg", "action"):
        for d in (gen / "src" / pkg / sub, gen / "idl" / pkg / sub,
                  gen / "type_description" / pkg / sub):
            if d.is_dir():
                (share / sub).mkdir(parents=True, exist_ok=True)
                for f in d.iterdir():
                    if f.is_file():
                        shutil.copyfile(f, share / sub / f.name)


CHECK = """
import importlib, sys
from rclpy.type_support import check_for_type_support
for pkg in sys.argv[1:]:
    for sub in ("msg", "action"):
        try:
            m = importlib.import_module(f"{pkg}.{sub}")
        except ModuleNotFoundError:
            continue
        names = [n for n in dir(m) if n[:1].isupper() and "_" not in n]
        assert names, f"{pkg}.{sub} is empty"
        for n in names:
            check_for_type_support(getattr(m, n))
"""


def main(argv):
    force = "--force" in argv
    os.environ.setdefault("AMENT_PREFIX_PATH", str(VENV))
    want = stamp_of()
    stamp = BUILD / "stamp"
    # one build at a time (two `scripts/setup` at once would step on each other)
    lock = open(VENV / ".ste_interfaces.lock", "w")
    fcntl.flock(lock, fcntl.LOCK_EX)
    if (not force and stamp.is_file() and stamp.read_text() == want
            and all(installed(p) for p in PACKAGES)):
        print(f"build_interfaces: up to date ({', '.join(PACKAGES)} in {SITE})")
        return 0
    missing = [c for c in (os.environ.get("CC", "gcc"), os.environ.get("CXX", "g++"))
               if shutil.which(c) is None]
    if missing:
        print(f"build_interfaces: no {' or '.join(missing)} to compile the interface packages",
              file=sys.stderr)
        return 1
    t0 = time.monotonic()
    if BUILD.exists():
        shutil.rmtree(BUILD)
    for pkg, (files, deps) in PACKAGES.items():
        gen = BUILD / "gen" / pkg
        out = BUILD / "out" / pkg
        with contextlib.redirect_stdout(io.StringIO()):  # the generators print every file
            generate(pkg, files, deps, gen)
        build(pkg, deps, gen, out)
        install(pkg, gen, out)
    stamp.write_text(want)
    # prove that every type loads its type support, in a fresh interpreter (which re-execs
    # with the venv's library path)
    env = {k: v for k, v in os.environ.items() if k != "_ROS_WHEELS_BOOTSTRAP_COMPLETE"}
    subprocess.run([sys.executable, "-c", CHECK, *PACKAGES], check=True, env=env)
    print(f"build_interfaces: built {', '.join(PACKAGES)} into {SITE} and {LIB} "
          f"in {time.monotonic() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

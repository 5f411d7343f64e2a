"""The direction of imports: falcon_core knows no task, the environment no agent, render no physics."""

import ast
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ALLOWED = {
    "falcon_core": {"numpy", "falcon_core"},
    "physics_minefield": {"numpy", "gymnasium", "pymunk", "physics_minefield", "render.scene", "render.draw"},
    "render": {"numpy", "cv2", "imageio_ffmpeg", "matplotlib", "render"},
}


def imports(path: Path) -> set[str]:
    """Every module a file imports (absolute names), at any depth of the file."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def allowed(name: str, package: str) -> bool:
    top = name.split(".")[0]
    if top in sys.stdlib_module_names or top == "__future__":
        return True
    return any(name == a or name.startswith(a + ".") or (a == top and "." not in a) for a in ALLOWED[package])


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_each_package_imports_only_what_its_layer_may(package):
    files = [p for p in (ROOT / package).rglob("*.py") if "lab" not in p.relative_to(ROOT / package).parts]
    assert files
    wrong = sorted(f"{p.relative_to(ROOT)}: {n}" for p in files for n in imports(p) if not allowed(n, package))
    assert wrong == []


def test_the_environment_loads_the_drawing_code_only_when_a_frame_is_asked_for():
    """At module level physics_minefield uses render.scene only; render.draw (OpenCV) is imported in render()."""
    for path in (ROOT / "physics_minefield").glob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("render"):
                assert node.module == "render.scene", f"{path.name} imports {node.module} at module level"


def test_the_agent_reaches_its_implementations_only_through_the_backend_object():
    """TDFalcon and BPQLearner (the APIs) have no backend branches; the reference and the kernel know nothing of
    each other."""
    core = ROOT / "falcon_core"
    implementations = {"falcon_core.reference", "falcon_core._falcon_kernel", "falcon_core._bp_kernel"}
    for api in ("td_falcon.py", "bp_q.py"):
        assert not imports(core / api) & implementations, api
        source = (core / api).read_text()
        assert "self._backend.act(" in source and "self._backend.learn(" in source
        assert not [word for word in ("_kernel", "_numpy", "_compiled", "BPReference", "BPCompiled") if word in source]
    assert not imports(core / "reference.py") & implementations


#: the attributes of a network's owner (falcon_core.node_arrays and its compiled twin) behind its arrays
OWNED = {"_w", "_norm", "_inv", "_wins", "_marks", "version", "n", "capacity"}


def test_only_the_owner_of_the_arrays_writes_them():
    """No Python module of falcon_core but the owner's assigns to an owner's arrays, counts, marks or version, and
    no Cython module but the compiled owner's writes through the network's pointers or sets its version."""
    core = ROOT / "falcon_core"
    wrong = []
    for path in core.glob("*.py"):
        if path.name == "node_arrays.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            targets = node.targets if isinstance(node, ast.Assign) else [getattr(node, "target", None)]
            for target in targets:
                while isinstance(target, ast.Subscript):
                    target = target.value
                if isinstance(target, ast.Attribute) and target.attr in OWNED:
                    owner = ast.unparse(target.value)
                    if "nodes" in owner or owner.endswith("art"):
                        wrong.append(f"{path.name}:{node.lineno}: {ast.unparse(target)}")
    pointer = re.compile(r"\b(w1|w2|w3|norm1|inv1|inv2|inv3|marks)\[[^]]*\]\s*[-+]?=(?!=)")
    owner_write = re.compile(r"\bnet\.(?!c_)\w+(\[[^]]*\])*\s*[-+]?=(?!=)|\bnet\.\w+\[[^]]*\]\s*[-+]?=(?!=)")
    for path in core.glob("*.pyx"):
        if path.name in ("_node_arrays.pyx", "_bp_kernel.pyx"):  # the owner; the BP kernel has no fusion ART network
            continue
        for number, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#")[0]
            if pointer.search(code) or owner_write.search(code):
                wrong.append(f"{path.name}:{number}: {line.strip()}")
    assert wrong == []


def cython_classes(path: Path) -> dict[str, int]:
    """Each class of a Cython file and its length in lines (to the next line at the left margin)."""
    lengths, current, lines = {}, None, path.read_text().splitlines()
    for number, line in enumerate([*lines, "end"]):
        if line and not line[0].isspace() and not line.startswith("#"):
            if current:
                lengths[current[0]] = number - current[1]
            found = re.match(r"(cdef )?class (\w+)", line)
            current = (found.group(2), number) if found else None
    return lengths


def test_no_python_class_over_300_lines_and_no_cython_class_over_400():
    long = []
    for package in ALLOWED:
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ClassDef) and node.end_lineno - node.lineno + 1 > 300:
                    long.append(f"{path.relative_to(ROOT)}: {node.name}")
        for path in (ROOT / package).rglob("*.pyx"):
            long += [f"{path.relative_to(ROOT)}: {name}" for name, size in cython_classes(path).items() if size > 400]
    assert long == []
    assert cython_classes(ROOT / "falcon_core" / "_falcon_kernel.pyx")["Kernel"] > 100  # the scan finds classes

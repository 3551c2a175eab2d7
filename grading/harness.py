"""Check a notebook's exercises in one process, without executing the notebook.

    python grading/harness.py notebooks/NN_topic.ipynb [--wrong-answers grading/wrong_answers]
                                                       [--right-answers grading/right_answers]

For every ``# BEGIN QUESTION`` of the notebook (format: grading/README.md Part 1) this runs the
notebook's FIRST code cell (the set-up: imports, seed) once, then, each from a fresh copy of the
set-up's namespace:

- the instructor's solution cell, then each of the question's test cells (visible and hidden);
- the unanswered stub: the solution cell as ``otter assign`` releases it (otter's own
  ``replace_solutions``: the lines between the SOLUTION markers become ``...``);
- each wrong answer listed for the question in ``<wrong-answers>/<notebook stem>.py`` (a dict
  ``WRONG_ANSWERS = {question: {label: complete solution-cell source}}``);
- each right answer listed in ``<right-answers>/<notebook stem>.py`` (``RIGHT_ANSWERS``, same
  shape), which must pass every test;
- the automatic package-call answer: a function with the solution's name and signature that only
  calls the first of the question's declared answer functions (``ANSWER_FUNCTIONS = {question:
  ["package.module:qualname", ...]}`` in the same file; for a class, it constructs it).

The solution cell and every test run under ``ilcourse.exercises.forbid_package`` of the question's
``ANSWER_FUNCTIONS``, so an answer that calls the package's version fails every test, not only the
visible package-call test.

Test cells run as otter runs them: converted to a doctest by otter's own functions and run by
otter's ``run_doctest``, so a test that prints or shows a value fails here as it fails in grading.
A cell that runs longer than ``--cell-timeout`` seconds fails. Prints one JSON report::

    {"notebook": ..., "wrong_answers_file": ... | null, "right_answers_file": ... | null,
     "unknown_questions": [...], "setup_error": null | "the set-up cell's exception",
     "questions": [{"name", "points", "tests": [{"hidden": bool}], "function": "<def name>",
                    "answer_functions": [...], "answer_functions_error": null | "...",
                    "solution": [passed per test], "stub": [...], "wrong": {label: [...]},
                    "right": {label: [...]}, "package_call": [...] | null,
                    "static_problems": ["<a cell before the exercise imports ...>", ...],
                    "messages": {"solution" | "stub" | "wrong:<label>" | "right:<label>"
                                 | "package_call": [failure text per test]}}]}

``static_problems`` come from the notebook's cells alone (:func:`static_problems`): an answer
function imported or its source shown before the exercise ends, the first test not the
package-call test, or a later cell using or rebinding the student's function.

Run it in a fresh interpreter per notebook (tests/test_exercises.py does), so one notebook's set-up
cannot leak into another's.
"""

import argparse
import ast
import contextlib
import copy
import importlib.util
import io
import json
import random
import re
import runpy
import signal
import sys
from pathlib import Path

import nbformat

GRADING_DIR = Path(__file__).resolve().parent
DEFAULT_WRONG_ANSWERS = GRADING_DIR / "wrong_answers"
DEFAULT_RIGHT_ANSWERS = GRADING_DIR / "right_answers"


def _load_release():
    spec = importlib.util.spec_from_file_location("ilcourse_grading_release",
                                                  GRADING_DIR / "release.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


release = _load_release()


def unanswered(solution_source: str) -> str:
    """The solution cell as the student release has it (otter assign's own transformation)."""
    from otter.assign.solutions import replace_solutions
    from otter.utils import get_source

    cell = nbformat.v4.new_code_cell(solution_source)
    return "\n".join(replace_solutions(get_source(cell), "python"))


def solution_lines(cell_source: str) -> list[str]:
    """The lines a solution cell holds between its ``# BEGIN/END SOLUTION`` markers, and those ending
    in ``# SOLUTION`` (without the marker), stripped: what the student release must never show."""
    lines, inside = [], False
    for line in cell_source.splitlines():
        if line.strip().startswith("# END SOLUTION"):
            inside = False
        if inside or line.rstrip().endswith("# SOLUTION"):
            lines.append(line.split("# SOLUTION")[0].strip())
        if line.strip().startswith("# BEGIN SOLUTION"):
            inside = True
    return lines


def is_hidden(test_source: str) -> bool:
    """otter's rule: a test is hidden when its first line is a comment with the word 'hidden'."""
    first = test_source.split("\n", 1)[0]
    return first.lstrip().startswith("#") and bool(re.search(r"\bhidden\b", first, re.I))


def doctest_body(test_source: str) -> str:
    """The doctest otter assign writes for a test cell (its ``TestsManager.read_test``)."""
    from otter.assign.tests_manager import _AnnotationRemover
    from otter.assign.utils import str_to_doctest

    lines = test_source.split("\n")
    if is_hidden(test_source):
        lines = lines[1:]  # otter drops a hidden test's first line
    code = ast.unparse(_AnnotationRemover().visit(ast.parse("\n".join(lines))))
    return "\n".join(str_to_doctest(code.split("\n"), []))


def parse(nb) -> tuple[str, list[dict]]:
    """(set-up cell source, [{name, points, solution, tests: [source], begin, end,
    solution_cell, test_cells}]) of a notebook; the last four are cell indices."""
    code_cells = [cell for cell in nb.cells if cell.cell_type == "code"]
    if not code_cells:
        raise ValueError("the notebook has no code cell (the set-up cell comes first)")
    questions, question, block = [], None, None
    for index, cell in enumerate(nb.cells):
        if release.is_marker(cell, "BEGIN QUESTION"):
            import yaml

            config = yaml.safe_load(cell.source.split("\n", 1)[1])
            question = {"name": config["name"], "points": config["points"], "solution": None,
                        "tests": [], "begin": index, "end": None, "test_cells": []}
            questions.append(question)
        elif release.is_marker(cell, "END QUESTION"):
            if question is not None:
                question["end"] = index
            question = None
        elif cell.cell_type == "raw":
            match = re.fullmatch(r"#\s*(BEGIN|END)\s+(SOLUTION|TESTS)",
                                 release._first_line(cell), re.I)
            if match:
                block = match.group(2).upper() if match.group(1).upper() == "BEGIN" else None
        elif cell.cell_type == "code" and question is not None and block == "SOLUTION":
            question["solution"] = cell.source
            question["solution_cell"] = index
        elif cell.cell_type == "code" and question is not None and block == "TESTS":
            question["tests"].append(cell.source)
            question["test_cells"].append(index)
    return code_cells[0].source, questions


def _python(source: str) -> str:
    """A cell's source as plain Python (IPython's ``!`` and ``%`` lines become calls)."""
    from IPython.core.inputtransformer2 import TransformerManager

    return TransformerManager().transform_cell(source)


class CellTimeout(Exception):
    pass


@contextlib.contextmanager
def _time_limit(seconds: float):
    def stop(signum, frame):
        raise CellTimeout(f"stopped after {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, stop)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


class Namespace:
    """The set-up cell's namespace and the global random states right after it, to start every
    answer from the same point."""

    def __init__(self, setup_source: str, timeout: float):
        self.globals = {"__name__": "__main__"}
        with contextlib.redirect_stdout(io.StringIO()), _time_limit(timeout):
            exec(compile(_python(setup_source), "<set-up cell>", "exec"), self.globals)
        self.states = self._random_states()

    @staticmethod
    def _random_states():
        states = {"random": random.getstate()}
        if "numpy" in sys.modules:
            states["numpy"] = sys.modules["numpy"].random.get_state()
        if "torch" in sys.modules:
            states["torch"] = sys.modules["torch"].get_rng_state()
        return states

    def fresh(self) -> dict:
        """A copy: plain data (lists, arrays, generators) copied, modules and functions shared."""
        random.setstate(self.states["random"])
        if "numpy" in self.states:
            sys.modules["numpy"].random.set_state(self.states["numpy"])
        if "torch" in self.states:
            sys.modules["torch"].set_rng_state(self.states["torch"])
        fresh = {}
        for name, value in self.globals.items():
            try:
                fresh[name] = value if callable(value) or isinstance(value, type(sys)) else (
                    copy.deepcopy(value))
            except Exception:  # not copyable (an env, a file): shared
                fresh[name] = value
        return fresh


def _guard(answer_functions: list[str]):
    """``forbid_package`` of the answer functions (nothing to forbid: a no-op)."""
    if not answer_functions:
        return contextlib.nullcontext()
    from ilcourse.exercises import forbid_package

    return forbid_package(*answer_functions)


def run_answer(namespace: Namespace, solution_source: str, tests: list[str],
               timeout: float, answer_functions: list[str] = ()) -> tuple[list[bool], list[str]]:
    """Run one answer (a complete solution cell) and then each test, all under the guard of the
    answer functions; (passed, messages) per test."""
    from otter.test_files.ok_test import run_doctest

    env = namespace.fresh()
    try:
        with contextlib.redirect_stdout(io.StringIO()), _time_limit(timeout), _guard(
                answer_functions):
            exec(compile(_python(solution_source), "<solution cell>", "exec"), env)
    except BaseException as err:  # noqa: BLE001 - a wrong answer may raise anything
        if isinstance(err, KeyboardInterrupt):
            raise
        message = f"the solution cell raised {type(err).__name__}: {err}"
        return [False] * len(tests), [message] * len(tests)
    passed, messages = [], []
    for index, test in enumerate(tests):
        try:
            with _time_limit(timeout), _guard(answer_functions):
                ok, message = run_doctest(f"test {index}", doctest_body(test), env)
        except CellTimeout as err:
            ok, message = False, str(err)
        passed.append(bool(ok))
        messages.append(message[-2000:])
    return passed, messages


def load_wrong_answers(path: Path) -> dict:
    if not path.is_file():
        return {}
    answers = runpy.run_path(str(path)).get("WRONG_ANSWERS")
    if not isinstance(answers, dict):
        raise ValueError(f"{path} must define WRONG_ANSWERS = {{question: {{label: source}}}}")
    return answers


def load_right_answers(path: Path) -> tuple[dict, dict]:
    """(ANSWER_FUNCTIONS, RIGHT_ANSWERS) of a right-answers file ({} and {} without one)."""
    if not path.is_file():
        return {}, {}
    module = runpy.run_path(str(path))
    functions, answers = module.get("ANSWER_FUNCTIONS", {}), module.get("RIGHT_ANSWERS", {})
    if not isinstance(functions, dict) or not all(
            isinstance(v, list) and all(isinstance(t, str) for t in v) for v in functions.values()):
        raise ValueError(f"{path} must define ANSWER_FUNCTIONS = {{question: "
                         "['package.module:qualname', ...]}")
    if not isinstance(answers, dict) or not all(isinstance(v, dict) for v in answers.values()):
        raise ValueError(f"{path} must define RIGHT_ANSWERS = {{question: {{label: source}}}}")
    return functions, answers


def _definitions(source: str) -> list:
    """The top-level ``def`` and ``class`` statements of a cell."""
    try:
        tree = ast.parse(_python(source))
    except SyntaxError:
        return []
    return [node for node in tree.body
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))]


def student_function(solution_source: str, tests: list[str] = ()) -> str | None:
    """The name the student defines: the solution cell's first ``def``/``class`` that the first
    test uses (else its first one); None when the cell defines nothing."""
    names = [node.name for node in _definitions(solution_source)]
    if tests:
        try:
            used = {node.id for node in ast.walk(ast.parse(_python(tests[0])))
                    if isinstance(node, ast.Name)}
        except SyntaxError:
            used = set()
        for name in names:
            if name in used:
                return name
    return names[0] if names else None


def package_call_answer(solution_source: str, target: str, name: str | None = None) -> str:
    """An answer that only calls the package: ``name`` with the solution's signature, calling
    ``target`` ("package.module:qualname") with the same arguments.

    A solution that defines a class becomes the package's class (the target's class when the
    target is a method), so constructing it is calling the package.
    """
    module_name, qualname = target.split(":")
    parts = qualname.split(".")
    nodes = {node.name: node for node in _definitions(solution_source)}
    name = name or next(iter(nodes), None)
    node = nodes.get(name)
    lookup = (f"    import importlib\n    _target = importlib.import_module({module_name!r})\n"
              f"    for _part in {parts!r}:\n        _target = getattr(_target, _part)\n")
    if isinstance(node, ast.ClassDef) or node is None:
        owner = parts if len(parts) == 1 else parts[:-1]
        lookup = lookup.replace(repr(parts), repr(owner))
        return (f"def _package_object():\n{lookup}    return _target\n\n\n"
                f"{name or 'answer'} = _package_object()\n")
    args = node.args
    call = [a.arg for a in args.posonlyargs + args.args]
    if args.vararg:
        call.append(f"*{args.vararg.arg}")
    call += [f"{a.arg}={a.arg}" for a in args.kwonlyargs]
    if args.kwarg:
        call.append(f"**{args.kwarg.arg}")
    keyword = "async def" if isinstance(node, ast.AsyncFunctionDef) else "def"
    return (f"{keyword} {name}({ast.unparse(args)}):\n{lookup}"
            f"    return _target({', '.join(call)})\n")


# --- static checks from the notebook's cells -----------------------------------------------------


def _tree(source: str):
    try:
        return ast.parse(_python(source))
    except SyntaxError:
        return None


def _target_names(target: str) -> tuple[str, str, str]:
    """(module, the module's last part, the top-level object's name) of a target."""
    module_name, qualname = target.split(":")
    return module_name, module_name.rsplit(".", 1)[-1], qualname.split(".")[0]


def answer_leaks(source: str, answer_functions: list[str]) -> list[str]:
    """What a cell does that shows an answer function: imports its module or it, or asks for
    its source (``inspect.getsource``, ``??``). One sentence per finding."""
    found = []
    tree = _tree(source)
    for target in answer_functions:
        module_name, last, obj = _target_names(target)
        parent = module_name.rsplit(".", 1)[0] if "." in module_name else ""
        for node in ast.walk(tree) if tree is not None else []:
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name == module_name or alias.name.startswith(module_name + "."):
                        found.append(f"imports {module_name} (`{ast.unparse(node)}`), the module "
                                     f"of {target}")
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = {alias.name for alias in node.names}
                if node.module == parent and last in names:
                    found.append(f"imports {module_name} (`{ast.unparse(node)}`), the module of "
                                 f"{target}")
                elif node.module.split(".")[0] == "ilcourse" and (obj in names or "*" in names) \
                        and (node.module == module_name or obj in names):
                    found.append(f"imports {obj} (`{ast.unparse(node)}`), the answer function "
                                 f"{target}")
            elif isinstance(node, ast.Call):
                func = ast.unparse(node.func)
                if func.split(".")[-1] in {"getsource", "getsourcelines", "getsourcefile"} and any(
                        re.search(rf"\b{re.escape(obj)}\b", ast.unparse(arg))
                        for arg in node.args):
                    found.append(f"shows the source of {target} (`{ast.unparse(node)}`)")
        if re.search(rf"\b{re.escape(obj)}\w*(\.\w+)*\?\?", source):
            found.append(f"shows the source of {target} with `??`")
    return found


def _first_test_problems(question: dict, answer_functions: list[str]) -> list[str]:
    """The first test must be visible and call the student's function inside
    ``with forbid_package(<exactly the answer functions>):``."""
    tests = question["tests"]
    if not tests:
        return ["has no test"]
    first = tests[0]
    if is_hidden(first):
        return ["the first test is hidden; it must be the visible package-call test"]
    tree = _tree(first)
    function = student_function(question["solution"] or "", tests)
    guards = []
    for node in ast.walk(tree) if tree is not None else []:
        if isinstance(node, ast.With):
            for item in node.items:
                call = item.context_expr
                if isinstance(call, ast.Call) and ast.unparse(call.func).split(".")[-1] == \
                        "forbid_package":
                    guards.append((call, node))
    if not guards:
        return ["the first test does not run the answer under `with forbid_package(...)`"]
    problems = []
    call, block = guards[0]
    given = [arg.value for arg in call.args if isinstance(arg, ast.Constant)]
    if len(given) != len(call.args) or sorted(given) != sorted(answer_functions) or len(
            set(given)) != len(given):
        problems.append(f"the first test's forbid_package({', '.join(map(ast.unparse, call.args))}"
                        f") must name exactly ANSWER_FUNCTIONS {answer_functions}")
    used = {node.id for stmt in block.body for node in ast.walk(stmt) if isinstance(node, ast.Name)}
    if function and function not in used:
        problems.append(f"the first test does not call {function} inside its forbid_package block")
    return problems


def static_problems(nb, answer_functions: dict) -> dict[str, list[str]]:
    """{question: [problem]}: what the notebook's cells show or do wrong around each exercise.

    - a code cell before the question's ``# END QUESTION`` (the set-up cell included) imports an
      answer function or its module, or shows its source;
    - the first test is not the visible package-call test of exactly the answer functions;
    - a code cell after the exercise uses the student's function (the solution cell's ``def``
      name) or rebinds it (a ``def``, an assignment or an import of the same name): the release
      has ``...`` there, and hidden tests run at the end of the notebook.
    """
    _, questions = parse(nb)
    problems = {}
    for question in questions:
        name, found = question["name"], []
        functions = answer_functions.get(name, [])
        end = question["end"] if question["end"] is not None else len(nb.cells)
        for index, cell in enumerate(nb.cells[:end]):
            if cell.cell_type == "code" and index not in question["test_cells"]:
                found += [f"cell {index} {leak}" for leak in answer_leaks(cell.source, functions)]
        found += _first_test_problems(question, functions)
        function = student_function(question["solution"] or "", question["tests"])
        for index in range(end + 1, len(nb.cells)):
            cell = nb.cells[index]
            tree = _tree(cell.source) if cell.cell_type == "code" else None
            if tree is None or not function:
                continue
            uses = rebinds = False
            for node in ast.walk(tree):
                if isinstance(node, ast.Name) and node.id == function:
                    uses |= isinstance(node.ctx, ast.Load)
                    rebinds |= isinstance(node.ctx, ast.Store)
                elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    rebinds |= node.name == function
                elif isinstance(node, (ast.Import, ast.ImportFrom)):
                    rebinds |= any((alias.asname or alias.name.split(".")[0]) == function
                                   for alias in node.names)
            if uses:
                found.append(f"cell {index}, after the exercise, uses the student's {function} "
                             "(use the package's version there)")
            if rebinds:
                found.append(f"cell {index}, after the exercise, rebinds {function} (hidden tests "
                             "run at the end of the notebook: they would test that instead)")
        problems[name] = found
    return problems


def check_notebook(path: Path, wrong_answers_dir: Path = DEFAULT_WRONG_ANSWERS,
                   timeout: float = 120, right_answers_dir: Path = DEFAULT_RIGHT_ANSWERS) -> dict:
    """The report described in the module doc, for one notebook."""
    path = Path(path)
    nb = nbformat.read(path, as_version=4)
    setup, questions = parse(nb)
    wrong_file = Path(wrong_answers_dir) / f"{path.stem}.py"
    wrong = load_wrong_answers(wrong_file)
    right_file = Path(right_answers_dir) / f"{path.stem}.py"
    answer_functions, right = load_right_answers(right_file)
    names = {q["name"] for q in questions}
    report = {"notebook": path.name, "wrong_answers_file": str(wrong_file) if wrong_file.is_file()
              else None, "right_answers_file": str(right_file) if right_file.is_file() else None,
              "unknown_questions": sorted((set(wrong) | set(right) | set(answer_functions))
                                          - names),
              "setup_error": None, "questions": []}
    static = static_problems(nb, answer_functions)
    try:
        namespace = Namespace(setup, timeout)
    except BaseException as err:  # noqa: BLE001 - reported, so the test can name the cause
        if isinstance(err, KeyboardInterrupt):
            raise
        return report | {"setup_error": f"{type(err).__name__}: {err}"}
    for question in questions:
        tests, name = question["tests"], question["name"]
        functions = answer_functions.get(name, [])
        function = student_function(question["solution"], tests)
        entry = {"name": name, "points": question["points"],
                 "tests": [{"hidden": is_hidden(test)} for test in tests], "function": function,
                 "answer_functions": functions, "answer_functions_error": None, "wrong": {},
                 "right": {}, "package_call": None, "static_problems": static[name],
                 "messages": {}}
        if functions:
            try:
                from ilcourse.exercises import resolve

                for target in functions:
                    resolve(target)
            except (ImportError, ValueError) as err:
                entry["answer_functions_error"] = str(err)
                functions = []  # run without the guard; the tests report the error
        answers = {"solution": question["solution"], "stub": unanswered(question["solution"])}
        answers |= {f"wrong:{label}": source for label, source in wrong.get(name, {}).items()}
        answers |= {f"right:{label}": source for label, source in right.get(name, {}).items()}
        if functions:
            answers["package_call"] = package_call_answer(question["solution"], functions[0],
                                                          function)
        for key, source in answers.items():
            passed, messages = run_answer(namespace, source, tests, timeout, functions)
            kind, _, label = key.partition(":")
            if label:
                entry[kind][label] = passed
            else:
                entry[key] = passed
            entry["messages"][key] = messages
        report["questions"].append(entry)
    return report


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("notebook", type=Path)
    parser.add_argument("--wrong-answers", type=Path, default=DEFAULT_WRONG_ANSWERS)
    parser.add_argument("--right-answers", type=Path, default=DEFAULT_RIGHT_ANSWERS)
    parser.add_argument("--cell-timeout", type=float, default=120)
    args = parser.parse_args(argv)
    report = check_notebook(args.notebook, args.wrong_answers, args.cell_timeout,
                            args.right_answers)
    sys.stdout.write(json.dumps(report) + "\n")


if __name__ == "__main__":
    main()

"""A user's world that raises, told in one line: what it raised, and where in the user's own file.

The lab calls user code in four places: a variant's module as it is imported, its constructor, and its
``reset`` and ``step``. Whatever they raise (but KeyboardInterrupt, SystemExit and the like) becomes a
``WorldError``, a ``ParameterError`` the command line prints as one line, such as
``the environment raised ValueError: length=1 is not allowed (corridor.py, line 19, in __init__)``,
with the whole traceback kept beside it (``minefield --traceback`` prints it). A return that breaks
Gymnasium's API is named by the rule it breaks. The package's own input errors (a ``ParameterError``,
a ``MinefieldError``) already name what is wrong and pass unchanged; so does any error of the package's
own environments that no user code took part in (a bug of the package keeps its traceback).
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import site
import sysconfig
import traceback
from collections.abc import Iterator
from pathlib import Path

from falcon_core import ParameterError
from physics_minefield.errors import MinefieldError
from physics_minefield.lab.storage import SOURCE_PACKAGES


def _library_folders() -> tuple[str, ...]:
    """The folders whose code is not the user's: the package's own, the standard library, the installed packages."""
    folders = set()
    for name in SOURCE_PACKAGES:
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.origin:
            folders.add(Path(spec.origin).resolve().parent)
    paths = sysconfig.get_paths()
    found = [paths.get(key) for key in ("stdlib", "platstdlib", "purelib", "platlib")]
    found += [*getattr(site, "getsitepackages", list)(), getattr(site, "getusersitepackages", str)()]
    folders |= {Path(p).resolve() for p in found if p}
    return tuple(sorted(f"{folder}{os.sep}" for folder in folders))


_LIBRARY = _library_folders()
#: the rules of Gymnasium's API the lab reads the environment by
STEP_RULE = "step must return (observation, reward, terminated, truncated, info)"
RESET_RULE = "reset must return (observation, info) with info a dict"
_UNPACKING = ("values to unpack", "cannot unpack non-iterable")
_LONGEST = 400  # characters of a message kept on the line (the whole of it is in the traceback)


class WorldError(ParameterError):
    """User code of an environment raised, or broke Gymnasium's API; the message is one line that says what
    and where, ``traceback_text`` the original traceback (kept across processes: it is pickled with it)."""

    def __init__(self, message: str, traceback_text: str = "") -> None:
        super().__init__(message)
        self.traceback_text = traceback_text

    def __reduce__(self) -> tuple:
        return type(self), (str(self), self.traceback_text)


def is_user_file(filename: str) -> bool:
    """Whether code of ``filename`` is the user's: not the package's, not the standard library's or an
    installed package's, and not generated (``<string>``, ``<frozen ...>``)."""
    if not filename or filename.startswith("<"):
        return False
    return not os.path.realpath(filename).startswith(_LIBRARY)


def _place(error: BaseException) -> tuple[str, int, str] | None:
    """(file, line, function) of the innermost frame of ``error``'s traceback in a user's file, else of its
    innermost frame (None: no frame at all)."""
    frames = list(traceback.walk_tb(error.__traceback__))
    if not frames:
        return None
    chosen = next((f for f in reversed(frames) if is_user_file(f[0].f_code.co_filename)), frames[-1])
    frame, line = chosen
    return frame.f_code.co_filename, line, frame.f_code.co_name


def whole_traceback(error: BaseException) -> str:
    """The traceback of ``error`` as Python prints it, from the program's start: the callers of the frame that
    caught it first (an exception's own traceback starts there), then the frames it passed through."""
    told = traceback.TracebackException.from_exception(error)
    if error.__traceback__ is not None:
        outer = traceback.extract_stack(error.__traceback__.tb_frame)[:-1]
        told.stack = traceback.StackSummary.from_list([*outer, *told.stack])
    return "".join(told.format())


def in_user_code(error: BaseException) -> bool:
    """Whether any frame of ``error``'s traceback lies in a user's file."""
    return any(is_user_file(frame.f_code.co_filename) for frame, _ in traceback.walk_tb(error.__traceback__))


def _where(place: tuple[str, int, str] | None) -> str:
    return "" if place is None else f" ({Path(place[0]).name}, line {place[1]}, in {place[2]})"


def _one_line(text: str) -> str:
    text = " ".join(text.split())
    return text if len(text) <= _LONGEST else text[: _LONGEST - 3] + "..."


def _is_own(cls: type | None) -> bool:
    """Whether an environment class is one of the package's own."""
    return cls is not None and cls.__module__.partition(".")[0] in SOURCE_PACKAGES


def world_error(error: BaseException, subject: str = "the environment", cls: type | None = None) -> BaseException:
    """The one-line ``WorldError`` of ``error`` raised by user code (``subject`` says whose), or ``error`` itself:
    a ``WorldError`` already, an input error of the package's own, or an error of the package's own
    environment class ``cls`` with no user code in its traceback."""
    if isinstance(error, (ParameterError, MinefieldError)) or not isinstance(error, Exception):
        return error
    if _is_own(cls) and not in_user_code(error):
        return error
    text = _one_line(str(error))
    message = f"{subject} raised {type(error).__name__}{': ' + text if text else ''}{_where(_place(error))}"
    return WorldError(message, whole_traceback(error))


def api_error(rule: str, got: str, env: object, method: str, error: BaseException | None = None) -> WorldError:
    """The ``WorldError`` of a return that breaks Gymnasium's ``rule``: what came back, and where the method is."""
    cls = type(getattr(env, "unwrapped", env))
    code = getattr(getattr(cls, method, None), "__code__", None)
    where = f" ({Path(code.co_filename).name}, line {code.co_firstlineno}, in {cls.__name__}.{method})" if code else ""
    text = whole_traceback(error) if error is not None else "".join(traceback.format_stack()[:-1])
    return WorldError(f"the environment broke Gymnasium's API: {rule}; {_one_line(got)}{where}", text)


def _described(value: object) -> str:
    if isinstance(value, (tuple, list)):
        return f"a {type(value).__name__} of {len(value)} values"
    return f"a value of type {type(value).__name__}"


@contextlib.contextmanager
def user_code(subject: str = "the environment", cls: type | None = None) -> Iterator[None]:
    """Run the body as a call into user code: what it raises leaves as ``world_error(error, subject, cls)``
    (``with user_code(): env.render()``)."""
    try:
        yield
    except Exception as error:
        raise world_error(error, subject, cls) from None


def _unpacking(error: BaseException) -> bool:
    return isinstance(error, (ValueError, TypeError)) and any(words in str(error) for words in _UNPACKING)


def reset(env: object, **arguments: object) -> tuple[object, dict]:
    """``env.reset(**arguments)`` as user code, its return checked against Gymnasium's ``(observation, info)``."""
    cls = type(getattr(env, "unwrapped", env))
    try:
        result = env.reset(**arguments)  # type: ignore[attr-defined]
    except Exception as error:
        if _unpacking(error) and not in_user_code(error) and not _is_own(cls):  # a wrapper read what reset returned
            raise api_error(RESET_RULE, f"its return does not unpack so ({error})", env, "reset", error) from None
        raise world_error(error, cls=cls) from None
    if not isinstance(result, (tuple, list)) or len(result) != 2 or not isinstance(result[1], dict):
        got = f"it returned {_described(result)}"
        if isinstance(result, (tuple, list)) and len(result) == 2:
            got = f"its info is {_described(result[1])}"
        raise api_error(RESET_RULE, got, env, "reset")
    return result


def step_error(error: BaseException, env: object, result: object = None) -> BaseException:
    """What ``rollout.play`` raises for ``error`` of a step: ``result`` is what ``env.step`` returned when the error
    came from the lab's reading of it (None: from the step itself)."""
    cls = type(getattr(env, "unwrapped", env))
    if not isinstance(error, Exception) or isinstance(error, (ParameterError, MinefieldError)):
        return error
    if result is not None:
        if not isinstance(result, (tuple, list)) or len(result) != 5:
            return api_error(STEP_RULE, f"it returned {_described(result)}", env, "step", error)
        _, reward, terminated, truncated, info = result
        if not isinstance(info, dict):
            return api_error(STEP_RULE + " with info a dict", f"its info is {_described(info)}", env, "step", error)
        try:
            float(reward)
        except (TypeError, ValueError):
            return api_error(STEP_RULE + " with a number as reward", f"its reward is {reward!r}", env, "step", error)
        try:
            bool(terminated), bool(truncated)
        except (TypeError, ValueError):
            rule = STEP_RULE + " with terminated and truncated booleans"
            return api_error(rule, f"they are {terminated!r} and {truncated!r}", env, "step", error)
    elif _unpacking(error) and not in_user_code(error) and not _is_own(cls):  # a wrapper read what step returned
        return api_error(STEP_RULE, f"its return does not unpack so ({error})", env, "step", error)
    return world_error(error, cls=cls)

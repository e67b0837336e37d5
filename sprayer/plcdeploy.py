"""Put a built program on a running OpenPLC v3 through its web server, the way
its pages do it, and check that the PLC then runs this very build.

Login (the form's csrf_token), upload-program, upload-program-action,
compile-program, then poll compilation-logs for OpenPLC's own last line:
"Compilation finished successfully!" (then start_plc) or "... with errors!"
(then never start_plc: OpenPLC would run the OLD binary under the NEW
program's name). After the start, the program's build id (st_build_id) and
heartbeat (st_heartbeat) are read over Modbus TCP. Every failure is a
DeployError with a one-line message; compiler lines come with it, mapped
to the project's own .st files.
"""
from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from urllib.parse import urlsplit

import requests

DEFAULT_LOGIN = ("openplc", "openplc")
OK_LINE = "Compilation finished successfully!"
ERROR_LINE = "Compilation finished with errors!"
_CSRF = re.compile(r"value='([^']+)'\s+name='csrf_token'")
_HIDDEN = re.compile(r"value='([^']*)' id='(prog_file|epoch_time)'")
_IEC2C_LINE = re.compile(r"^\S*?st_files/\d+\.st:(?P<line>\d+)-(?P<col>\d+)(?:\.\.\d+-\d+)?: (?P<kind>error|warning): "
                         r"(?P<msg>.*)$", re.M)
_GXX_LINE = re.compile(r"^\S+:\d+:\d+: (?:fatal )?error: .*$", re.M)


class DeployError(RuntimeError):
    """A deploy that did not end with this build running; str() is one line, `details` the compiler's lines."""

    def __init__(self, message: str, details: list[str] | None = None):
        super().__init__(message)
        self.details = details or []


@dataclass
class Deployed:
    program: str
    build_id: int | None
    version: int | None
    heartbeat: tuple[int, int]
    seconds: float                  # from the upload to the PLC answering with this build
    compile_log: str = field(repr=False, default="")

    def describe(self) -> str:
        bid = "none" if self.build_id is None else f"16#{self.build_id:08X}"
        ver = "?" if self.version is None else f"{self.version >> 8}.{self.version & 0xFF}"
        return (f"running: {self.program}, build {bid}, version {ver}, heartbeat {self.heartbeat[0]} -> "
                f"{self.heartbeat[1]}, {self.seconds:.1f} s from upload to running")


def refuse_default_login(user: str, password: str, allow: bool) -> None:
    if (user, password) == DEFAULT_LOGIN and not allow:
        raise DeployError("refusing OpenPLC's factory login openplc/openplc: anyone who reaches the PLC can log in "
                          "with it and load a program that opens the valves; set another password on OpenPLC's "
                          "Users page (or pass --allow-default-login on a bench PLC)")


class OpenPlcWeb:
    """OpenPLC's web UI (port 8080) as a client: one session, its CSRF token."""

    def __init__(self, url: str, timeout: float = 10.0):
        parts = urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.hostname:
            raise DeployError(f"{url!r} is not an http(s):// URL of an OpenPLC web server (e.g. http://plc:8080)")
        self.url = url.rstrip("/")
        self.host = parts.hostname
        self.timeout = timeout
        self.session = requests.Session()
        self.csrf: str | None = None

    def _get(self, path: str, **kw) -> requests.Response:
        return self._call("GET", path, **kw)

    def _post(self, path: str, **kw) -> requests.Response:
        return self._call("POST", path, **kw)

    def _call(self, method: str, path: str, **kw) -> requests.Response:
        try:
            r = self.session.request(method, self.url + path, timeout=self.timeout, **kw)
        except requests.RequestException as exc:
            raise DeployError(f"cannot reach OpenPLC at {self.url} ({method} {path}): {_short(exc)}") from exc
        if r.status_code >= 400:
            raise DeployError(f"OpenPLC at {self.url} answered {r.status_code} to {method} {path}: "
                              "not an OpenPLC v3 web server, or another version")
        if path not in ("/login",) and "/login" in r.url and "csrf_token" in r.text:
            raise DeployError(f"OpenPLC at {self.url} sent {method} {path} back to its login page: the session was lost")
        return r

    def login(self, user: str, password: str) -> None:
        page = self._get("/login")
        m = _CSRF.search(page.text)
        if not m or "username" not in page.text:
            raise DeployError(f"{self.url} is not an OpenPLC web server: no OpenPLC login form at /login")
        self.csrf = m.group(1)
        r = self._post("/login", data={"username": user, "password": password, "csrf_token": self.csrf},
                       allow_redirects=False)
        if r.status_code != 302 or "dashboard" not in r.headers.get("Location", ""):
            raise DeployError(f"OpenPLC at {self.url} refused the login of {user!r}: bad user or password")

    def upload(self, name: str, description: str, st_text: str) -> str:
        """Upload and register a program file; OpenPLC's name for it (N.st)."""
        r = self._post("/upload-program", files={"file": ("sprayer.st", st_text.encode("utf-8"), "text/plain")},
                       data={"csrf_token": self.csrf})
        hidden = dict((k, v) for v, k in _HIDDEN.findall(r.text))
        if "prog_file" not in hidden or "epoch_time" not in hidden:
            raise DeployError(f"OpenPLC at {self.url} did not take the upload: {_page_text(r.text)}")
        r = self._post("/upload-program-action", data={
            "prog_name": name, "prog_descr": description, "prog_file": hidden["prog_file"],
            "epoch_time": hidden["epoch_time"], "csrf_token": self.csrf})
        if f"compile-program?file={hidden['prog_file']}" not in r.text:
            raise DeployError(f"OpenPLC at {self.url} did not register the program: {_page_text(r.text)}")
        return hidden["prog_file"]

    def compile(self, prog_file: str, timeout: float, on_line: Callable[[str], None] | None = None) -> tuple[bool, str]:
        """Start the compile and follow its log to OpenPLC's last line; (succeeded, log).
        Raises DeployError when it does not finish in `timeout` seconds."""
        self._get("/compile-program", params={"file": prog_file})
        deadline = time.monotonic() + timeout
        shown = 0
        while True:
            log = self._get("/compilation-logs").text
            lines = log.splitlines()
            if on_line:
                for line in lines[shown:]:
                    on_line(line)
            shown = len(lines)
            if OK_LINE in log:
                return True, log
            if ERROR_LINE in log:
                return False, log
            if time.monotonic() > deadline:
                raise DeployError(f"the compile on OpenPLC at {self.url} did not finish in {timeout:.0f} s "
                                  f"(last line: {lines[-1] if lines else 'none'}); the PLC was not started")
            time.sleep(0.3)

    def start(self) -> None:
        self._get("/start_plc")

    def stop(self) -> None:
        self._get("/stop_plc")

    def set_hardware_layer(self, layer: str, psm_code: str) -> None:
        """OpenPLC's Hardware page: the layer the next compile builds in, and the psm script.
        (The page then asks the browser to recompile the active program; the deploy that
        follows compiles its own.)"""
        self._get("/hardware")
        r = self._post("/hardware", data={"hardware_layer": layer, "custom_layer_code": psm_code,
                                          "csrf_token": self.csrf})
        if "compile-program" not in r.text:
            raise DeployError(f"OpenPLC at {self.url} did not take the hardware layer {layer!r}: {_page_text(r.text)}")

    def dashboard(self) -> dict[str, str]:
        text = self._get("/dashboard").text
        out = {}
        for key in ("Program", "File"):
            m = re.search(rf"<b>{key}:</b>\s*([^<]*)</p>", text)
            out[key.lower()] = m.group(1).strip() if m else ""
        out["status"] = "Running" if re.search(r"Status:\s*<font[^>]*>Running", text) else "Stopped"
        return out


def _short(exc: Exception) -> str:
    text = str(exc)
    m = re.search(r"\[Errno -?\d+\] [^'\")]+|Connection refused|timed out|Name or service not known", text)
    return m.group(0) if m else text.splitlines()[0][:160]


def _page_text(html: str) -> str:
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", html)).strip()[:160] or "(empty page)"


def compiler_lines(log: str, line_map) -> list[str]:
    """OpenPLC's compiler messages, iec2c's located in the project's files through `line_map`."""
    out = []
    for m in _IEC2C_LINE.finditer(log):
        file, line = line_map(int(m["line"]))
        out.append(f"{file}:{line}:{m['col']}: OpenPLC iec2c: {m['kind']}: {m['msg'].strip()}")
    if not out:
        out = [m.group(0) for m in _GXX_LINE.finditer(log)]
    return out


def check_running(read: Callable[[list[str]], dict], want_build: int | None, timeout: float) -> tuple[dict, dict]:
    """Two reads of the build id, version and heartbeat: the second once the heartbeat moved.
    The build id is judged on the second: until its first scan a PLC publishes 0 (OpenPLC serves
    Modbus before that, seconds before with the psm layer). Raises DeployError when the PLC runs
    another build or its heartbeat stands still."""
    names = ["st_heartbeat", "st_version"] + (["st_build_id"] if want_build is not None else [])

    def other_build(values: dict) -> None:
        if want_build is not None and values["st_build_id"] != want_build:
            raise DeployError(f"the PLC runs build 16#{values['st_build_id']:08X}, not this build "
                              f"16#{want_build:08X}: another program answers on Modbus (is it the right PLC and port?)")
    first = read(names)
    if want_build is not None and first["st_build_id"] != 0:
        other_build(first)                 # a published id is past the first scan: judged at once
    deadline = time.monotonic() + timeout
    while True:
        time.sleep(0.1)
        second = read(names)
        if second["st_heartbeat"] != first["st_heartbeat"]:
            break
        if time.monotonic() > deadline:
            raise DeployError(f"the PLC's heartbeat (st_heartbeat) stays at {first['st_heartbeat']} for "
                              f"{timeout:.0f} s: the program does not scan")
    other_build(second)
    return first, second

"""``rehab serve [--host 127.0.0.1] [--port 8000] [--data DIR]``: the clinic's web app (docs/web.md)."""

from __future__ import annotations

import argparse

from rehablfd.cli import _args

HELP = (
    "Start the clinic's web app (upload and approve demonstrations, patients, live simulated sessions, "
    "progress) on the session database in --data; listens on 127.0.0.1 unless --host says otherwise "
    "(behind a TLS proxy on a clinic network: docs/web.md)."
)


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port 1-65535, got {text!r}") from None
    if not 1 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port 1-65535, got {text!r}")
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1: this computer only)",
    )
    p.add_argument("--port", type=_port, default=8000, help="TCP port (default 8000)")
    p.add_argument(
        "--data",
        type=_args.path,
        help="folder of the database and the uploads (default: $REHAB_DATA or "
        "~/.local/share/rehab-lfd)",
    )
    p.add_argument(
        "--secure-cookies",
        action="store_true",
        help="mark the session cookie Secure: set it when the app is reached over HTTPS (docs/web.md)",
    )
    p.add_argument(
        "--max-upload-mb",
        type=_args.positive_float,
        default=512.0,
        help="largest upload accepted [MB] (default 512)",
    )
    p.add_argument(
        "--sim-speed",
        type=_args.positive_float,
        default=1.0,
        help="pace of simulated sessions against the wall clock (default 1: real time)",
    )


def run(args: argparse.Namespace) -> int:
    from rehablfd.errors import MissingDependencyError

    try:
        import uvicorn

        from rehablfd.web.app import create_app
        from rehablfd.web.config import WebConfig, default_data_dir
    except ModuleNotFoundError as exc:
        raise MissingDependencyError(
            f"rehab serve needs '{exc.name}': pip install 'rehab-lfd[web]'"
        ) from exc
    config = WebConfig(
        data_dir=args.data or default_data_dir(),
        secure_cookies=args.secure_cookies,
        max_upload_bytes=int(args.max_upload_mb * 1e6),
        sim_speed=args.sim_speed,
    )
    app = create_app(config)
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(
            f"warning: listening on {args.host}: other computers can reach this app; put it behind TLS "
            "(docs/web.md) and start it with --secure-cookies"
        )
    print(
        f"rehab-lfd clinic on http://{args.host}:{args.port}/ (data in {config.data_dir}); Ctrl-C stops it"
    )
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning", server_header=False)
    return 0

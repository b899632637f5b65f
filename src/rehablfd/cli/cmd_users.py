"""``rehab users add NAME --role therapist|admin [--data DIR]``: accounts of the web app."""

from __future__ import annotations

import argparse
import getpass
import sys

from rehablfd.cli import _args

HELP = (
    "Manage the web app's accounts: 'add NAME --role therapist|admin' (the password from a prompt, or the "
    "first line of stdin when it is not a terminal), 'list'."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("add", "list"), help="what to do")
    p.add_argument("name", nargs="?", help="account name (add)")
    p.add_argument(
        "--role", choices=("therapist", "admin"), help="the account's role (add; required)"
    )
    p.add_argument(
        "--data",
        type=_args.path,
        help="the web app's data folder (default: $REHAB_DATA or ~/.local/share/rehab-lfd)",
    )


def _password() -> str:
    if sys.stdin.isatty():
        first = getpass.getpass("password: ")
        if getpass.getpass("again: ") != first:
            from rehablfd.errors import ParameterError

            raise ParameterError("the two passwords differ; nothing was created")
        return first
    return sys.stdin.readline().rstrip("\r\n")


def run(args: argparse.Namespace) -> int:
    from rehablfd.errors import MissingDependencyError, ParameterError

    try:
        from rehablfd.web.config import WebConfig, default_data_dir
        from rehablfd.web.security import check_password_strength, hash_password
    except ModuleNotFoundError as exc:
        raise MissingDependencyError(
            f"rehab users needs '{exc.name}': pip install 'rehab-lfd[web]'"
        ) from exc
    from rehablfd.store.clinic import ClinicStore, check_user_name

    config = WebConfig(data_dir=args.data or default_data_dir())
    if args.action == "list":
        with ClinicStore.open(config.db_path, create=False) as store:
            for u in store.users():
                print(f"{u.name}\t{u.role}\t{'active' if u.active else 'disabled'}")
        return 0
    if not args.name:
        raise ParameterError("users add: give the account's NAME")
    if args.role is None:
        raise ParameterError("users add: give --role therapist or --role admin")
    name = check_user_name(args.name)
    password = _password()
    check_password_strength(password)
    config.prepare()
    with ClinicStore.open(config.db_path) as store:
        uid = store.add_user(name, args.role, hash_password(password))
        store.audit(
            None, "add account", None, f"{name} ({args.role}), id {uid}, from the command line"
        )
    config.restrict_db()
    print(f"created {args.role} account {name!r} in {config.db_path}")
    return 0

"""Screenshots of the dashboard's main pages for the README, taken from the real stack.

    python -m tests.browser.screenshots [--out docs/screenshots] [--generations 8] [--duration 3]
        [--pages runs new-run run run-phone share compare library account replay-3d]

Starts the API and a worker on the embedded default in a temporary folder, runs a small
optimization to completion (and, for the compare page, a second one under another effort
model), and saves the runs list, the new run form, the run page (laptop and phone), the share
page, the compare page, the library against speed, the account page (webhooks) and the run
page's 3D replay (`--pages` picks some of them).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from tests.browser.conftest import CHROMIUM, CHROMIUM_ARGS
from tests.browser.live import ROOT, live_app

PAGES = (
    "runs",
    "new-run",
    "run",
    "run-phone",
    "share",
    "compare",
    "library",
    "account",
    "replay-3d",
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "screenshots")
    parser.add_argument("--preset", default="planar-walk-1.25")
    parser.add_argument("--generations", type=int, default=8)
    parser.add_argument("--popsize", type=int, default=6)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--timeout", type=float, default=900.0)
    parser.add_argument(
        "--warm-start",
        type=Path,
        help="start the run from this controller (e.g. data/controllers/planar-walk-1.25.json)",
    )
    parser.add_argument("--pages", nargs="+", choices=PAGES, default=list(PAGES))
    args = parser.parse_args()
    warm = None
    if args.warm_start:
        warm = {"values": json.loads(args.warm_start.read_text())["values"]}
    args.out.mkdir(parents=True, exist_ok=True)

    with live_app() as stack, stack.client() as api:
        run = api.post(
            "/api/runs",
            json={
                "preset": args.preset,
                "popsize": args.popsize,
                "generations": args.generations,
                "duration": args.duration,
                "seed": 7,
                "name": "screenshot run",
                **({"warm_start": warm} if warm else {}),
            },
        ).json()
        queued = api.post(
            "/api/runs",
            json={
                "preset": "walk-1.25",
                "popsize": 8,
                "generations": 50,
                "duration": 1.0,
                "seed": 2,
                "name": "waiting in the queue",
            },
        ).json()
        api.post(f"/api/runs/{queued['id']}/cancel")
        finished = [run]
        if "compare" in args.pages:  # the same run under the minimum-activation effort
            other = api.post(
                "/api/runs",
                json={
                    **{
                        k: run["config"][k]
                        for k in ("preset", "popsize", "generations", "duration")
                    },
                    "effort": "activation",
                    "seed": 7,
                    "name": "screenshot run, min. activation",
                    **({"warm_start": warm} if warm else {}),
                },
            ).json()
            finished.append(other)
        deadline = time.monotonic() + args.timeout
        for each in finished:
            while api.get(f"/api/runs/{each['id']}").json()["state"] not in {
                "COMPLETED",
                "FAILED",
            }:
                if time.monotonic() > deadline:
                    raise SystemExit(f"run {each['id']} did not finish\n{stack.logs()}")
                time.sleep(1)
        share = api.post(f"/api/runs/{run['id']}/shares", json={"label": "screenshots"}).json()

        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)

            def shoot(
                path: str,
                name: str,
                *,
                width: int = 1360,
                height: int = 900,
                token: str | None = stack.admin_token,
                wait: str = "main h1",
                full_page: bool = True,
                click: str | None = None,
                element: str | None = None,
            ) -> None:
                if name.removesuffix(".png") not in args.pages:
                    return
                context = browser.new_context(
                    viewport={"width": width, "height": height},
                    base_url=stack.url,
                    device_scale_factor=1,
                )
                page = context.new_page()
                sep = "&" if "?" in path else "?"
                page.goto(f"{path}{sep}token={token}" if token else path)
                if click:  # e.g. the 3D view's button, once the page is drawn
                    page.wait_for_selector(click, timeout=60_000)
                    page.click(click)
                page.wait_for_selector(wait, timeout=60_000)
                page.wait_for_timeout(1500)  # let the plots settle
                if element:  # one panel of the page
                    page.locator(element).screenshot(path=str(args.out / name))
                else:
                    page.screenshot(path=str(args.out / name), full_page=full_page)
                context.close()
                print(f"saved {args.out / name}")

            run_ready = "#gait-plots [data-signal='hip_flexion_deg'] .main-svg"
            shoot("/", "runs.png", wait="#runs-table tbody tr", full_page=False)
            shoot("/new", "new-run.png", wait="#f-target_speed", full_page=False)
            shoot(f"/runs/{run['id']}", "run.png", wait=run_ready)
            shoot(f"/runs/{run['id']}", "run-phone.png", width=390, height=844, wait=run_ready)
            shoot(share["url"], "share.png", token=None, wait=run_ready, full_page=False)
            if len(finished) > 1:
                ids = ",".join(str(each["id"]) for each in reversed(finished))
                shoot(
                    f"/compare?runs={ids}",
                    "compare.png",
                    wait="#compare-replays .compare-replay-item >> nth=1",
                )
            shoot(f"/library?runs={run['id']}", "library.png", wait="#speed-cot .main-svg")
            shoot("/account", "account.png", wait="#webhook-form", full_page=False)
            shoot(
                f"/runs/{run['id']}",
                "replay-3d.png",
                click=".replay-panel button[data-mode='3d']",
                wait="#replay3d-canvas",
                element=".replay-panel",
            )
            browser.close()


if __name__ == "__main__":
    main()

"""Retake the screenshots of docs/ui/ (README, "Browse the results" and "Run as Prefect
deployments") in headless Chromium, driven by Playwright.

Needs Debian's `chromium` and `pip install playwright` (any venv: it is not a gnp dependency).
After `gnp pipeline configs/smoke.yaml` (with `PREFECT_HOME` kept), serve both UIs and run:

    .venv/bin/mlflow ui --backend-store-uri sqlite:///mlflow.db --port 5000 &
    .venv/bin/prefect server start --host 127.0.0.1 --port 4200 &
    python docs/ui/screenshots.py EXPERIMENT_ID PIPELINE_FLOW_RUN_ID docs/ui
"""

from __future__ import annotations

import sys
import time

from playwright.sync_api import sync_playwright

MLFLOW, PREFECT = "http://127.0.0.1:5000", "http://127.0.0.1:4200"
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEW = "?workflowType=machine_learning"


def dismiss(page, *labels: str) -> None:
    """Close the pop-ups each UI opens on a fresh browser (MLflow's assistant, Prefect's news)."""
    for label in labels:
        try:
            page.get_by_text(label, exact=True).click(timeout=3000)
        except Exception:  # noqa: BLE001 - not shown this time
            try:
                page.get_by_label(label).first.click(timeout=1000)
            except Exception:  # noqa: BLE001
                pass
        time.sleep(1)


def main(experiment: str, flow_run: str, out: str) -> None:
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=FLAGS)
        page = browser.new_page(viewport={"width": 1500, "height": 860})
        page.goto(f"{MLFLOW}/#/experiments/{experiment}{VIEW}")
        page.wait_for_selector("text=Run Name", timeout=60000)
        time.sleep(3)
        dismiss(page, "Close")
        page.screenshot(path=f"{out}/mlflow-runs.png")
        box = page.get_by_test_id("search-box")
        box.fill("tags.`gnp.stage` = 'evaluate' and params.planner = 'mc'")
        box.press("Enter")
        time.sleep(4)
        page.mouse.click(318, 266)  # the sweep run's expander, first row
        time.sleep(2)
        page.mouse.click(296, 120)  # the chart view
        time.sleep(6)
        page.screenshot(path=f"{out}/mlflow-chart.png")
        page.goto(f"{MLFLOW}/#/models/gnp-boxes-gnp/versions/1{VIEW}")
        time.sleep(6)
        page.screenshot(path=f"{out}/mlflow-model-version.png")
        page.goto(f"{PREFECT}/runs/flow-run/{flow_run}")
        time.sleep(12)
        dismiss(page, "Skip", "Dismiss")
        page.screenshot(path=f"{out}/prefect-flow-run.png")
        browser.close()


if __name__ == "__main__":
    main(*sys.argv[1:4])

#!/usr/bin/env python3
"""Validates rehabplan's golden FHIR bundles (planner/app/tests/fixtures/fhir_bundle*.json).

Each file is parsed with the R4B models of PyPI's `fhir.resources` (8.x, pydantic 2): the
required elements, the element types and no unknown element. Those models do not check
required code bindings or invariants, so the few this export relies on are checked here:
Bundle.type, the status and intent codes, CarePlan cpl-3 (activity: reference or detail, not
both), every Quantity in UCUM, every urn:uuid reference resolving to an entry. A bundle
known to be broken must be rejected, so a validator that accepts anything fails too.

Prints "N passed, M failed"; exits 1 if anything failed.
"""

import copy
import json
import pathlib
import sys

from fhir.resources.R4B.bundle import Bundle

FIXTURES = pathlib.Path(__file__).resolve().parent.parent / "fixtures"

# required bindings, from the R4B value sets
BUNDLE_TYPES = {"document", "message", "transaction", "transaction-response", "batch",
                "batch-response", "history", "searchset", "collection"}
REQUEST_STATUS = {"draft", "active", "on-hold", "revoked", "completed", "entered-in-error",
                  "unknown"}
CAREPLAN_INTENT = {"proposal", "plan", "order", "option"}
REQUEST_INTENT = {"proposal", "plan", "directive", "order", "original-order", "reflex-order",
                  "filler-order", "instance-order", "option"}
UCUM = "http://unitsofmeasure.org"


def walk(node, path=""):
    """Yields (path, key, value) for every member of every object in the document."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield path, k, v
            yield from walk(v, f"{path}.{k}")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from walk(v, f"{path}[{i}]")


def problems(doc):
    """What is wrong with the bundle `doc` (a parsed JSON object); empty when it is valid."""
    found = []
    try:
        bundle = Bundle.model_validate_json(json.dumps(doc))
    except Exception as e:  # pydantic's ValidationError, or a wrong resourceType
        return [f"fhir.resources R4B: {e}"]
    if bundle.type not in BUNDLE_TYPES:
        found.append(f"Bundle.type {bundle.type!r}")
    urls = {e.fullUrl for e in bundle.entry or []}
    for i, e in enumerate(bundle.entry or []):
        r = e.resource
        kind = type(r).__name__
        if kind not in ("CarePlan", "ServiceRequest"):
            found.append(f"entry[{i}]: unexpected {kind}")
            continue
        if r.status not in REQUEST_STATUS:
            found.append(f"{kind}.status {r.status!r}")
        intents = CAREPLAN_INTENT if kind == "CarePlan" else REQUEST_INTENT
        if r.intent not in intents:
            found.append(f"{kind}.intent {r.intent!r}")
        if kind == "CarePlan":
            for j, a in enumerate(r.activity or []):
                if (a.reference is None) == (a.detail is None):
                    found.append(f"CarePlan.activity[{j}]: cpl-3 (reference or detail, not both)")
    for path, key, value in walk(doc):
        if key == "valueQuantity" and (value.get("system") != UCUM or "code" not in value):
            found.append(f"{path}.valueQuantity not coded in UCUM")
        if key == "reference" and isinstance(value, str) and value.startswith("urn:uuid:"):
            if value not in urls:
                found.append(f"{path}: {value} is no entry's fullUrl")
    return found


def broken(doc):
    """Copies of `doc`, each with one fault the checks must find."""
    faults = []
    d = copy.deepcopy(doc)
    del d["entry"][0]["resource"]["status"]
    faults.append(("CarePlan without status", d))
    d = copy.deepcopy(doc)
    d["entry"][0]["resource"]["intent"] = "maybe"
    faults.append(("CarePlan.intent not a code", d))
    d = copy.deepcopy(doc)
    d["entry"][0]["resource"]["subject"]["name"] = "Jane Doe"
    faults.append(("an element R4B does not have", d))
    d = copy.deepcopy(doc)
    d["entry"][0]["fullUrl"] = "urn:uuid:00000000-0000-8000-8000-000000000000"
    faults.append(("a reference to no entry", d))
    return faults


def main():
    files = sorted(FIXTURES.glob("fhir_bundle*.json"))
    passed = failed = 0
    if not files:
        print(f"no fhir_bundle*.json in {FIXTURES}")
        failed += 1
    for f in files:
        doc = json.loads(f.read_text())
        found = problems(doc)
        if found:
            failed += 1
            print(f"FAIL {f.name}:")
            for p in found:
                print(f"  {p}")
        else:
            passed += 1
            print(f"ok   {f.name}")
    # the checks themselves: a broken copy of the solved plan's bundle must fail
    solved = [f for f in files if f.name == "fhir_bundle.json"]
    for name, doc in broken(json.loads(solved[0].read_text())) if solved else []:
        if problems(doc):
            passed += 1
            print(f"ok   rejects {name}")
        else:
            failed += 1
            print(f"FAIL accepts {name}")
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

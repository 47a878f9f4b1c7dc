"""Uses a client generated from openapi.yaml by openapi-python-client to submit a scene, poll
the job and read its typed result (issue 19, item 15).

Run by tests/it/service/generated_client.rs with: PYTHONPATH=<generated package's parent>
python3 client_roundtrip.py BASE_URL TOKEN SCENE.json openapi.yaml. Exits non-zero, with the reason on
stderr, when a schema was lost in generation or a call does not give the typed answer.
"""

import json
import sys
import time

import yaml

from slopedem_client import AuthenticatedClient
from slopedem_client.api.jobs import get_job, submit_job
from slopedem_client.api.results import get_job_blocks, get_job_energy, get_job_result, get_job_summary
from slopedem_client import models


def main() -> None:
    base, token, scene_path, spec_path = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
    # Every object or enum schema of the document must have survived generation as a model
    # class (openapi-python-client drops a schema it cannot parse with only a warning).
    with open(spec_path) as f:
        schemas = yaml.safe_load(f)["components"]["schemas"]
    modelled = [n for n, sch in schemas.items() if sch.get("type") == "object" or "enum" in sch or "allOf" in sch]
    for name in ["Scene", "Job", "EnergyPage", "BlockList", "ResultDoc", "ResultSummary", "Kinematics", "Error"]:
        assert name in modelled, name
    missing = [n for n in modelled if not hasattr(models, n)]
    assert not missing, f"the generated client lost these schemas: {missing}"

    client = AuthenticatedClient(base_url=base, token=token, raise_on_unexpected_status=True)
    with open(scene_path) as f:
        scene = models.Scene.from_dict(json.load(f))
    job = submit_job.sync(client=client, body=scene)
    assert isinstance(job, models.Job), f"submit gave {type(job).__name__}: {job!r}"
    job_id = job.id

    deadline = time.time() + 60
    while True:
        job = get_job.sync(job_id, client=client)
        assert isinstance(job, models.Job), f"poll gave {type(job).__name__}"
        if str(job.status.value if hasattr(job.status, "value") else job.status) in ("done", "failed", "cancelled"):
            break
        assert time.time() < deadline, "the job did not finish in 60 s"
        time.sleep(0.1)
    status = job.status.value if hasattr(job.status, "value") else job.status
    assert status == "done", f"job ended {status}: {job.error}"

    result = get_job_result.sync(job_id, client=client)
    assert isinstance(result, models.ResultDoc), f"/result gave {type(result).__name__}"
    outcome = result.outcome.value if hasattr(result.outcome, "value") else result.outcome
    assert outcome in ("stable", "sliding", "unconverged", "diverged"), outcome
    assert len(result.energy) > 0 and isinstance(result.energy[0], models.EnergyRecord)
    assert len(result.blocks) > 0 and isinstance(result.blocks[0], models.BlockResult)

    summary = get_job_summary.sync(job_id, client=client)
    assert isinstance(summary, models.ResultSummary), f"/summary gave {type(summary).__name__}"
    assert summary.steps == result.steps

    blocks = get_job_blocks.sync(job_id, client=client)
    assert isinstance(blocks, models.BlockList)
    assert [b.id for b in blocks.blocks] == [b.id for b in result.blocks]

    energy = get_job_energy.sync(job_id, client=client)
    assert isinstance(energy, models.EnergyPage)

    print(json.dumps({"job": job_id, "outcome": outcome, "steps": result.steps,
                      "sliding": [b.id for b in result.blocks if b.sliding]}))


if __name__ == "__main__":
    main()

openapi: 3.1.0
info:
  title: slopedem
  version: "1"
  summary: Face-to-face rigid block DEM for rock slopes, as a job service.
  description: |
    Submit a scene document (contract section 1) as a job, poll it, and read its energy
    history, slide flags, final block states and result document (contract section 2).

    Units are SI. Every error has the shape `{"error": {"code", "message", "path"}}`, where
    `path` names the offending field: a JSON path into the scene (`blocks[3].polyhedron.faces[2]`),
    a query parameter (`limit`), the path parameter `id`, or a header (`Idempotency-Key`);
    it is null when no single field is at fault.

    When the server runs with `--api-token` (or `SLOPEDEM_API_TOKEN`), every `/v1` route
    requires `Authorization: Bearer <token>`; `/healthz`, `/openapi.yaml` and the browser view (`/`, `/jobs/{job}`,
    `/assets/{name}`, `/examples`, `/examples/{name}`) stay open.

    Query parameters are checked strictly: an unknown or repeated parameter is a 400 naming it.

    Connection-level limits answer in the same shape on every route (the `default`
    response): a request hyper cannot parse is 400 `malformed_request`, a URI over 8 KiB 414
    `uri_too_long`, more than 100 headers or a head over 64 KiB 431 `headers_too_large`, and a
    connection beyond `--max-connections` 503 `too_many_connections`. A request head must
    arrive within `--header-read-timeout-secs` and a connection silent for
    `--idle-timeout-secs` is closed.

    The job store is an embedded SQLite file (`--db PATH`, one server per file) or a
    PostgreSQL database (`--db postgres://USER:PASSWORD@HOST:PORT/DATABASE`, also
    `SLOPEDEM_DB`) that any number of servers share: the routes and the job life cycle are the
    same, and any server answers for every job (cancel included). On PostgreSQL a claimed job
    holds a lease (`--lease-seconds`, default 30) that its server renews while it runs; when
    its server dies, the job goes back to the queue once the lease has run out (partial history
    removed, the attempt counted) and another server runs it.
  license:
    name: MIT OR Apache-2.0
servers:
  - url: http://127.0.0.1:8080
security:
  - bearer: []
tags:
  - name: jobs
  - name: results
  - name: service
  - name: browser

paths:
  /v1/jobs:
    post:
      tags: [jobs]
      operationId: submitJob
      summary: Submit a scene as a job
      description: |
        The body is validated at once: malformed JSON (trailing data after the document
        included) is 400, a rejected scene 422 (with the JSON path of the first problem), a
        body over `--max-body-mb` 413, a `Content-Type` other than `application/json` 415 (no
        Content-Type at all is accepted), a body that does not arrive within
        `--body-timeout-secs` 408. At most `--max-concurrent-submits` bodies are read and
        validated at once; a submission waits up to 10 s for a slot, then gets 503
        `too_many_submissions` with `Retry-After`. Labels are at most 1024 bytes; block ids,
        material and joint names at most 256 (422). An accepted scene is stored exactly as
        received, with the SHA-256 of its canonical form and the solver version, and queued
        (202).

        With an `Idempotency-Key`, a retry with the same key and the same body returns the same
        job (200, its current state) instead of a new one; the same key with another body is 409.
      parameters:
        - $ref: "#/components/parameters/IdempotencyKey"
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: "#/components/schemas/Scene"
            examples:
              sliding_block:
                summary: examples/sliding-block.json, a block sliding down a 30° plane
                value: {"version": 1, "label": "block 1x1x1 on 30 deg plane, phi 20, c 0.0", "gravity": [4.904999999999999, 0.0, -8.495709211125344], "materials": {"rock": {"density": 2600.0}}, "joints": {"default": {"kn": 10000000000.0, "ks": 5000000000.0, "friction_deg": 20, "cohesion": 0.0, "tensile_strength": 0.0}}, "blocks": [{"id": "base", "material": "rock", "box": {"center": [0, 0, -0.5], "size": [40, 4, 1]}, "fixed": true}, {"id": "b1", "material": "rock", "box": {"center": [0, 0, 0.5], "size": [1, 1, 1]}}], "contacts": {"joint": "default", "tolerance": 1e-06}, "control": {"duration": 0.5, "max_steps": 5000000, "dt": null, "dt_factor": 0.1, "damping": {"mass": 0.0, "contact": 0.0}, "stop": {"mode": "none"}, "record_every": 10}}
      responses:
        "202":
          description: Queued.
          headers:
            Location:
              description: The job's URL.
              schema: { type: string }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
          links:
            GetJob: { operationId: getJob, parameters: { id: "$response.body#/id" } }
            CancelJob: { operationId: cancelJob, parameters: { id: "$response.body#/id" } }
            GetJobScene: { operationId: getJobScene, parameters: { id: "$response.body#/id" } }
            GetJobEnergy: { operationId: getJobEnergy, parameters: { id: "$response.body#/id" } }
            GetJobSlides: { operationId: getJobSlides, parameters: { id: "$response.body#/id" } }
            GetJobBlocks: { operationId: getJobBlocks, parameters: { id: "$response.body#/id" } }
            GetJobSummary: { operationId: getJobSummary, parameters: { id: "$response.body#/id" } }
            GetJobResult: { operationId: getJobResult, parameters: { id: "$response.body#/id" } }
        "200":
          description: An idempotent retry; the job the key was first used for.
          headers:
            Location:
              description: The job's URL.
              schema: { type: string }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
          links:
            GetJob: { operationId: getJob, parameters: { id: "$response.body#/id" } }
            CancelJob: { operationId: cancelJob, parameters: { id: "$response.body#/id" } }
            GetJobScene: { operationId: getJobScene, parameters: { id: "$response.body#/id" } }
            GetJobEnergy: { operationId: getJobEnergy, parameters: { id: "$response.body#/id" } }
            GetJobSlides: { operationId: getJobSlides, parameters: { id: "$response.body#/id" } }
            GetJobBlocks: { operationId: getJobBlocks, parameters: { id: "$response.body#/id" } }
            GetJobSummary: { operationId: getJobSummary, parameters: { id: "$response.body#/id" } }
            GetJobResult: { operationId: getJobResult, parameters: { id: "$response.body#/id" } }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "408": { $ref: "#/components/responses/BodyTimeout" }
        "409": { $ref: "#/components/responses/Conflict" }
        "413": { $ref: "#/components/responses/PayloadTooLarge" }
        "415": { $ref: "#/components/responses/UnsupportedMediaType" }
        "422": { $ref: "#/components/responses/InvalidScene" }
        "500": { $ref: "#/components/responses/InternalError" }
        "503": { $ref: "#/components/responses/Busy" }
        default: { $ref: "#/components/responses/ConnectionError" }
    get:
      tags: [jobs]
      operationId: listJobs
      summary: A page of jobs, newest first
      parameters:
        - $ref: "#/components/parameters/Status"
        - $ref: "#/components/parameters/ListLimit"
        - $ref: "#/components/parameters/Cursor"
      responses:
        "200":
          description: A page of jobs.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/JobList" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /v1/jobs/{id}:
    get:
      tags: [jobs]
      operationId: getJob
      summary: One job with its status and progress
      parameters:
        - $ref: "#/components/parameters/JobId"
      responses:
        "200":
          description: The job.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /v1/jobs/{id}/cancel:
    post:
      tags: [jobs]
      operationId: cancelJob
      summary: Cancel a job
      description: |
        A queued job is cancelled at once (200). A running job is asked to stop (202,
        `cancel_requested: true`); its solver stops cooperatively and the job ends as
        `cancelled` within a second. A job that has already finished is 409.
      parameters:
        - $ref: "#/components/parameters/JobId"
      responses:
        "200":
          description: The queued job is now cancelled.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "202":
          description: The running job was asked to stop.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /v1/jobs/{id}/scene:
    get:
      tags: [jobs]
      operationId: getJobScene
      summary: The scene exactly as submitted
      parameters:
        - $ref: "#/components/parameters/JobId"
      responses:
        "200":
          description: The request body of the submission, byte for byte.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Scene" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /v1/jobs/{id}/energy:
    get:
      tags: [results]
      operationId: getJobEnergy
      summary: Energy records by step range
      description: |
        Records with `from_step <= step <= to_step` in step order, at most `limit`. Readable
        while the job runs: the series grows batch by batch (each batch is one transaction).

        `next_from_step` is where to continue: the step of the next stored record when the page
        is full, the step after the last record returned while the job is still queued or
        running, and null once the job has finished and everything up to `to_step` was returned.
        `partial` is true when the job ended failed or cancelled: the history its last attempt
        stored is kept (retention policy: kept, marked partial, never extended; a requeued
        attempt's history is removed) and `attempt` says which attempt it is.

        With `Accept: text/csv` or `format=csv` the same records come as CSV: a header row
        `step,time,kinetic,kinetic_nonsliding,sliding_blocks`, then one record a line, and
        `next_from_step` in the `X-Next-From-Step` header when there is one. `format` wins over
        `Accept`. CSV pages default to the largest limit so that a spreadsheet download is
        complete for series up to 100,000 records.
      parameters:
        - $ref: "#/components/parameters/JobId"
        - $ref: "#/components/parameters/FromStep"
        - $ref: "#/components/parameters/ToStep"
        - $ref: "#/components/parameters/EnergyLimit"
        - $ref: "#/components/parameters/Trial"
        - $ref: "#/components/parameters/Format"
      responses:
        "200":
          description: A page of records.
          headers:
            X-Next-From-Step:
              description: CSV only; `next_from_step` when it is not null.
              schema: { type: integer, minimum: 0 }
            X-Partial:
              description: CSV only; `partial` (`true` or `false`).
              schema: { type: string, enum: ["true", "false"] }
            X-Attempt:
              description: CSV only; `attempt`.
              schema: { type: integer, minimum: 0 }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/EnergyPage" }
            text/csv:
              schema:
                type: string
                examples:
                  - "step,time,kinetic,kinetic_nonsliding,sliding_blocks\n0,0.0,0.0,0.0,0\n10,0.00227,0.0012,0.0,1\n"
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /v1/jobs/{id}/slides:
    get:
      tags: [results]
      operationId: getJobSlides
      summary: The slide flag of every block at a step
      description: |
        Rebuilt from the stored slide-flag transitions: every flag is false at step 0, and the
        flag at step N is the last transition at or before N. Blocks are those of the final
        result once the job is done, else those of the scene's `blocks` list (a slope form's
        generated blocks appear as they first change). Available while the job runs for every
        step up to its progress; a later step is 409.
      parameters:
        - $ref: "#/components/parameters/JobId"
        - $ref: "#/components/parameters/Step"
        - $ref: "#/components/parameters/Trial"
      responses:
        "200":
          description: The flags.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Slides" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /v1/jobs/{id}/blocks:
    get:
      tags: [results]
      operationId: getJobBlocks
      summary: Final state of every block, once done
      description: |
        `format=json` (the default) gives the `BlockList`. `format=f32` gives the same blocks
        in the same order as little-endian 32-bit floats, 10 per block (40 bytes: 4 MB for
        10^5 blocks, where the JSON is about 40 MB), for drawing large jobs:
        displacement x, y, z (m), rotation vector x, y, z (rad), velocity x, y, z (m/s), and
        flags (bit 0 sliding, bit 1 fixed, as a float). Block `i` is block `i` of the geometry
        document. The headers `X-Block-Count` and `X-Floats-Per-Block` (10) describe it.
      parameters:
        - $ref: "#/components/parameters/JobId"
        - name: format
          in: query
          required: false
          schema: { type: string, enum: [json, f32] }
      responses:
        "200":
          description: The blocks in scene order.
          headers:
            X-Block-Count:
              description: Number of blocks (format=f32).
              schema: { type: integer }
            X-Floats-Per-Block:
              description: Floats per block, 10 (format=f32).
              schema: { type: integer }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/BlockList" }
            application/octet-stream:
              schema: { type: string, format: binary }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /v1/jobs/{id}/history:
    get:
      tags: [results]
      operationId: getJobHistory
      summary: One block's history by step range (contract 1.1 §4, `control.history`)
      description: |
        The records the worker stored for `block` (with `from_step <= step <= to_step`, in
        step order, at most `limit`): every `control.history.every`-th step, the first and the
        last. Each record is the block's state as the result's `blocks` gives it: centroid
        displacement and rotation vector from the start state (the equilibrium start, when the
        run has one), velocity and angular velocity at the step. The last record of a finished
        job equals `/blocks`. Stored in the same transactions as the energy, so readable while
        the job runs; paging (`next_from_step`, `partial`, `attempt`) is as for `/energy`.

        With `Accept: text/csv` or `format=csv`: the header row
        `step,time,dx,dy,dz,rx,ry,rz,vx,vy,vz,wx,wy,wz`, one record a line (shortest
        round-trip decimals), `next_from_step` in `X-Next-From-Step`.

        409 `history_not_stored` (path `control.history`) when the job stores no history (its
        scene has no `control.history`, or nothing is stored yet) or none for this block.
        A job's history is bounded by `--max-job-history-records` (default 20,000,000 records,
        about 150 bytes each on SQLite): see `control.history` in the scene schema.
      parameters:
        - $ref: "#/components/parameters/JobId"
        - name: block
          in: query
          required: true
          description: The block's id.
          schema: { type: string }
        - $ref: "#/components/parameters/FromStep"
        - $ref: "#/components/parameters/ToStep"
        - $ref: "#/components/parameters/EnergyLimit"
        - $ref: "#/components/parameters/Trial"
        - $ref: "#/components/parameters/Format"
      responses:
        "200":
          description: A page of records.
          headers:
            X-Next-From-Step:
              description: CSV only; `next_from_step` when it is not null.
              schema: { type: integer, minimum: 0 }
            X-Partial:
              description: CSV only; `partial` (`true` or `false`).
              schema: { type: string, enum: ["true", "false"] }
            X-Attempt:
              description: CSV only; `attempt`.
              schema: { type: integer, minimum: 0 }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/HistoryPage" }
            text/csv:
              schema:
                type: string
                examples:
                  - "step,time,dx,dy,dz,rx,ry,rz,vx,vy,vz,wx,wy,wz\n0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0\n"
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /v1/jobs/{id}/frames:
    get:
      tags: [results]
      operationId: getJobFrame
      summary: Every block's pose at a step (contract 1.1 §4; needs `control.history.blocks` "all")
      description: |
        The displacement and rotation (and, added by slopedem, the velocity) of every block
        stored at the last history step at or before `step` (default: the last stored), in the result's block order; `step` in the
        answer is the history step served. At a finished job's last step the poses equal
        `/blocks`. Needs a history of `"all"` blocks: otherwise, or before anything is stored,
        409 `history_not_stored` naming `control.history`.

        `format=f32` (added by slopedem, for drawing large jobs: 4 MB for 10^5 blocks) gives
        the frame in the encoding of `/blocks?format=f32`: 10 little-endian 32-bit floats per
        block in the geometry document's order (displacement, rotation vector, velocity, and
        the flags as a float: bit 0 the block's slide flag at that step, bit 1 fixed), with
        the headers `X-Block-Count`, `X-Floats-Per-Block` (10), `X-Step` (the history step
        served) and `X-Time` (its time, s).
      parameters:
        - $ref: "#/components/parameters/JobId"
        - $ref: "#/components/parameters/Step"
        - $ref: "#/components/parameters/Trial"
        - name: format
          in: query
          required: false
          schema: { type: string, enum: [json, f32] }
      responses:
        "200":
          description: The poses.
          headers:
            X-Block-Count:
              description: Number of blocks (format=f32).
              schema: { type: integer }
            X-Floats-Per-Block:
              description: Floats per block, 10 (format=f32).
              schema: { type: integer }
            X-Step:
              description: The history step served (format=f32).
              schema: { type: integer }
            X-Time:
              description: Its time, s (format=f32).
              schema: { type: number }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/FramePage" }
            application/octet-stream:
              schema: { type: string, format: binary }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /v1/jobs/{id}/geometry:
    get:
      tags: [results]
      operationId: getJobGeometry
      summary: Every block's polyhedron at set-up, in the world frame (contract 1.1 §5)
      description: |
        Stored by the worker as soon as set-up has assembled the blocks (generated slope
        blocks included), so it is readable while the job runs; 409 `geometry_not_ready`
        before that (queued, or a set-up that failed). Blocks are in the result's block order.
        `slopedem run SCENE --geometry FILE` writes the same document.
      parameters:
        - $ref: "#/components/parameters/JobId"
      responses:
        "200":
          description: The geometry document.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Geometry" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /v1/jobs/{id}/summary:
    get:
      tags: [results]
      operationId: getJobSummary
      summary: The result document without its energy and blocks arrays, once done
      parameters:
        - $ref: "#/components/parameters/JobId"
      responses:
        "200":
          description: The summary.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/ResultSummary" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /v1/jobs/{id}/result:
    get:
      tags: [results]
      operationId: getJobResult
      summary: The full result document (contract section 2), once done
      description: >-
        The same document `slopedem run` writes for the scene, assembled from the stored summary,
        energy series and final blocks and streamed (chunked; the energy series a page at a
        time, so its size is not bounded by the server's memory). Fields come in another order
        than `slopedem run` writes them. A store failure after the first byte ends the body
        early (invalid JSON) rather than with an error document.
      parameters:
        - $ref: "#/components/parameters/JobId"
      responses:
        "200":
          description: The result document.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/ResultDoc" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /healthz:
    get:
      tags: [service]
      operationId: health
      summary: Liveness and database check (no token needed)
      security: []
      responses:
        "200":
          description: The service and its database answer.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Health" }
        "500": { $ref: "#/components/responses/InternalError" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /:
    get:
      tags: [browser]
      operationId: browserHome
      summary: The browser view, home page (no token needed)
      description: |
        The job list (status filter, cursor pages, live refresh), the submit form (a scene
        file or an example) and cancel. A static page embedded in the binary: it reads
        nothing from the store itself and calls the /v1 API from the browser, asking for the
        bearer token when one is needed (kept in sessionStorage). It loads nothing from
        outside the service (its Content-Security-Policy is 'self').
      security: []
      responses:
        "200":
          description: The page.
          content:
            text/html: { schema: { type: string } }
        default: { $ref: "#/components/responses/ConnectionError" }

  /jobs/{job}:
    get:
      tags: [browser]
      operationId: browserJob
      summary: The browser view of one job (no token needed)
      description: |
        Energy and sliding-block charts, the factor-of-safety trials, the 3D view of the
        blocks, the picked block's state, the kinematic check with its stereonet, downloads.
        The same static page as `/` for any `job`: whether the job exists is learnt by the
        page through the authenticated API.
      security: []
      parameters:
        - name: job
          in: path
          required: true
          schema: { type: string }
      responses:
        "200":
          description: The page.
          content:
            text/html: { schema: { type: string } }
        default: { $ref: "#/components/responses/ConnectionError" }

  /assets/{name}:
    get:
      tags: [browser]
      operationId: browserAsset
      summary: A script or style sheet of the browser view (no token needed)
      description: |
        `app.js`, `charts.js`, `view3d.js`, `stereonet.js`, `app.css`, and three.js 0.187.0
        (`three.module.js`, `three.core.js`, `OrbitControls.js`, `three-LICENSE.txt`), all
        embedded in the binary.
      security: []
      parameters:
        - name: name
          in: path
          required: true
          schema: { type: string }
      responses:
        "200":
          description: The asset.
          content:
            text/javascript: { schema: { type: string } }
            text/css: { schema: { type: string } }
            text/plain: { schema: { type: string } }
        "404":
          description: No asset of that name (`not_found`).
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Error" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /examples:
    get:
      tags: [browser]
      operationId: listExamples
      summary: Names of the example scenes (examples/*.json), embedded (no token needed)
      security: []
      responses:
        "200":
          description: The names.
          content:
            application/json:
              schema:
                type: object
                additionalProperties: false
                required: [examples]
                properties:
                  examples: { type: array, items: { type: string } }
        default: { $ref: "#/components/responses/ConnectionError" }

  /examples/{name}:
    get:
      tags: [browser]
      operationId: getExample
      summary: One example scene document, as in examples/NAME.json (no token needed)
      security: []
      parameters:
        - name: name
          in: path
          required: true
          description: The name, with or without `.json`.
          schema: { type: string }
      responses:
        "200":
          description: The scene document.
          content:
            application/json: { schema: { type: object } }
        "404":
          description: No example of that name (`not_found`).
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Error" }
        default: { $ref: "#/components/responses/ConnectionError" }

  /openapi.yaml:
    get:
      tags: [service]
      operationId: openapi
      summary: This document (no token needed)
      security: []
      responses:
        "200":
          description: OpenAPI 3.1 description of the API (this document).
          content:
            application/yaml:
              schema: { type: object, required: [openapi, paths] }
        default: { $ref: "#/components/responses/ConnectionError" }

components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: Only when the server runs with `--api-token` / `SLOPEDEM_API_TOKEN`.

  parameters:
    JobId:
      name: id
      in: path
      required: true
      description: Job id (a UUID v7). Anything that is not a known job id is 404.
      schema: { type: string }
    IdempotencyKey:
      name: Idempotency-Key
      in: header
      required: false
      description: 1 to 255 visible ASCII characters chosen by the client, e.g. a UUID.
      schema: { type: string, minLength: 1, maxLength: 255 }
    Status:
      name: status
      in: query
      required: false
      description: Only jobs in these states, comma-separated without spaces (e.g. `queued,running`).
      schema:
        type: string
        pattern: "^(queued|running|done|failed|cancelled)(,(queued|running|done|failed|cancelled))*$"
    ListLimit:
      name: limit
      in: query
      required: false
      description: Page size.
      schema: { type: integer, minimum: 1, maximum: 1000, default: 50 }
    Cursor:
      name: cursor
      in: query
      required: false
      description: "`next_cursor` of the previous page (opaque; only cursors this server gave out are accepted)."
      schema: { type: string, pattern: "^j1\\.0*[1-9a-f][0-9a-f]{0,14}$" }
    FromStep:
      name: from_step
      in: query
      required: false
      description: First step, inclusive.
      schema: { type: integer, minimum: 0, maximum: 9223372036854775807, default: 0 }
    ToStep:
      name: to_step
      in: query
      required: false
      description: Last step, inclusive; before `from_step` the page is empty.
      schema: { type: integer, minimum: 0, maximum: 9223372036854775807 }
    EnergyLimit:
      name: limit
      in: query
      required: false
      description: At most this many records (default 1000 for JSON, 100000 for CSV).
      schema: { type: integer, minimum: 1, maximum: 100000 }
    Trial:
      name: trial
      in: query
      required: false
      description: Strength-reduction trial (0 for a dynamic run).
      schema: { type: integer, minimum: 0, maximum: 1000000, default: 0 }
    Format:
      name: format
      in: query
      required: false
      description: "`csv` or `json`; overrides the Accept header."
      schema: { type: string, enum: [json, csv] }
    Step:
      name: step
      in: query
      required: false
      description: The step (default the last stored one).
      schema: { type: integer, minimum: 0, maximum: 9223372036854775807 }

  responses:
    BadRequest:
      description: Malformed JSON body, or an invalid query parameter or header (named in `path`).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
          examples:
            malformed:
              value: { error: { code: malformed_json, message: "expected `,` or `}` at line 3 column 5", path: "" } }
            parameter:
              value: { error: { code: invalid_parameter, message: "query parameter limit must be between 1 and 100000, got 0", path: limit } }
    Unauthorized:
      description: A token is configured and the request did not carry it.
      headers:
        WWW-Authenticate:
          schema: { type: string }
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    NotFound:
      description: No job with this id.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
          example: { error: { code: job_not_found, message: "no job with id 0193...", path: id } }
    Conflict:
      description: |
        The request conflicts with the job's state: cancelling a finished job (`job_finished`),
        an `Idempotency-Key` reused with another body (`idempotency_key_reused`), results of a
        job that is not done (`result_not_ready`), slide flags at a step not reached yet
        (`step_not_reached`), the geometry of a job whose set-up has not stored it
        (`geometry_not_ready`), a block history or frame the job's `control.history` does not
        store (`history_not_stored`, path `control.history`).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    PayloadTooLarge:
      description: The body is larger than `--max-body-mb`.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    InvalidScene:
      description: >-
        Well-formed JSON that is not an acceptable scene; `path` is the JSON path. This includes
        a scene over the server's resource budgets, estimated from the document alone before it
        is accepted: `control.record_every` (energy records of one run or trial over
        `--max-job-records`, or records driving the memory estimate), `contacts.lp_refine`
        (lumped points driving the memory estimate over `--max-job-memory-mb`), `blocks` or
        `slope.max_blocks` (blocks and contacts driving it; or all blocks' vertices over
        `--max-vertices`), `blocks[i].polyhedron.vertices` / `.faces` (one polyhedron over
        `--max-block-vertices`, checked before its validation runs). The message gives the
        estimate and the limit.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
          example: { error: { code: invalid_scene, message: "friction angle must be in [0, 90) degrees, got 95", path: joints.default.friction_deg } }
    BodyTimeout:
      description: The body did not arrive within `--body-timeout-secs` (`body_timeout`).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    UnsupportedMediaType:
      description: The body's Content-Type is not `application/json` (`unsupported_media_type`, path `Content-Type`).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    Busy:
      description: All `--max-concurrent-submits` slots stayed busy for 10 s (`too_many_submissions`); retry after `Retry-After` seconds.
      headers:
        Retry-After:
          schema: { type: integer }
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    ConnectionError:
      description: |
        A connection-level rejection, on any route: 400 `malformed_request` (not parseable as
        HTTP/1.1), 414 `uri_too_long` (over 8 KiB), 431 `headers_too_large` (over 100 headers
        or a 64 KiB head), 503 `too_many_connections` (over `--max-connections`).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    InternalError:
      description: The database or the server failed; details are in the server log.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }

  schemas:
    Error:
      type: object
      additionalProperties: false
      required: [error]
      properties:
        error:
          type: object
          additionalProperties: false
          required: [code, message, path]
          properties:
            code:
              type: string
              enum:
                - malformed_json
                - invalid_scene
                - payload_too_large
                - job_not_found
                - route_not_found
                - method_not_allowed
                - invalid_parameter
                - invalid_header
                - job_finished
                - idempotency_key_reused
                - result_not_ready
                - step_not_reached
                - history_not_stored
                - geometry_not_ready
                - not_found
                - unauthorized
                - storage_error
                - internal
                - unsupported_media_type
                - body_timeout
                - too_many_submissions
                - uri_too_long
                - malformed_request
                - headers_too_large
                - too_many_connections
            message: { type: string, description: What is wrong, in words. }
            path:
              type: [string, "null"]
              description: The offending field ("" for the document root), or null.

    JobStatus:
      type: string
      enum: [queued, running, done, failed, cancelled]

    Outcome:
      type: string
      enum: [stable, sliding, unconverged, diverged]

    Progress:
      type: object
      additionalProperties: false
      required: [trial, step, time, kinetic, bracket]
      properties:
        trial: { type: integer, minimum: 0, description: Strength-reduction trial (0 for a dynamic run). }
        step: { type: integer, minimum: 0, description: Steps done in that trial. }
        time: { type: number, description: Simulated time, s. }
        kinetic: { type: number, description: Kinetic energy at the last record, J. }
        bracket:
          description: The current [stable, failed] bracket of a factor-of-safety search; null otherwise.
          oneOf:
            - { type: array, items: { type: number }, minItems: 2, maxItems: 2 }
            - { type: "null" }

    Job:
      type: object
      additionalProperties: false
      required: [id, status, label, outcome, progress, created_at, started_at, finished_at, error,
                 attempts, cancel_requested, scene_hash, solver_version]
      properties:
        id: { type: string, description: UUID v7 (ids sort by submission time). }
        status: { $ref: "#/components/schemas/JobStatus" }
        label: { type: string, description: The scene's label. }
        outcome:
          description: The result's outcome once done.
          oneOf:
            - { $ref: "#/components/schemas/Outcome" }
            - { type: "null" }
        progress: { $ref: "#/components/schemas/Progress" }
        created_at: { type: string, description: Submission time, RFC 3339 UTC. }
        started_at: { type: [string, "null"], description: Start of the current or last attempt. }
        finished_at: { type: [string, "null"] }
        error: { type: [string, "null"], description: Why the job failed or was cancelled. }
        attempts:
          type: integer
          minimum: 0
          description: |
            Times a worker has claimed the job; a job interrupted 3 times (a crash, or on
            PostgreSQL a lease that ran out because its server died) stays failed.
        cancel_requested: { type: boolean }
        scene_hash: { type: string, description: SHA-256 of the scene's canonical JSON. }
        solver_version: { type: string }

    JobList:
      type: object
      additionalProperties: false
      required: [jobs, next_cursor]
      properties:
        jobs:
          type: array
          items: { $ref: "#/components/schemas/Job" }
        next_cursor:
          type: [string, "null"]
          description: Pass as `cursor` for the next page; null on the last page.

    EnergyRecord:
      type: object
      additionalProperties: false
      required: [step, time, kinetic, kinetic_nonsliding, sliding_blocks]
      properties:
        step: { type: integer, minimum: 0 }
        time: { type: number, description: Simulated time, s. }
        kinetic: { type: number, description: "Ek = Σ ½·m·|v|² + ½·ωᵀ·I·ω over the free blocks, J." }
        kinetic_nonsliding: { type: number, description: "E'k = Ek − Ek of the blocks flagged sliding, J." }
        sliding_blocks: { type: integer, minimum: 0 }

    EnergyPage:
      type: object
      additionalProperties: false
      required: [job, trial, records, next_from_step, partial, attempt]
      properties:
        job: { type: string }
        trial: { type: integer, minimum: 0 }
        records:
          type: array
          items: { $ref: "#/components/schemas/EnergyRecord" }
        next_from_step:
          type: [integer, "null"]
          minimum: 0
          description: >-
            Where to continue; null when nothing more will be stored and all of it was returned.
            Null does not by itself mean the run is complete: see `partial`.
        partial:
          type: boolean
          description: >-
            True when the job ended failed or cancelled. Its history is kept as its last
            attempt stored it (up to the step it stopped at, at most --max-job-records records
            per run or trial) and never extended; it is not a complete run. A requeued attempt's
            history (shutdown, crash, lost lease) is removed before the job runs again.
        attempt:
          type: integer
          minimum: 0
          description: The attempt whose history this is (1 for the first claim, 0 if never claimed).

    HistoryRecord:
      type: object
      additionalProperties: false
      required: [step, time, displacement, rotation, velocity, angular_velocity]
      properties:
        step: { type: integer, minimum: 0 }
        time: { type: number, description: Simulated time, s. }
        displacement: { $ref: "#/components/schemas/Vec3", description: "Centroid displacement from the start state, m." }
        rotation: { $ref: "#/components/schemas/Vec3", description: "Rotation vector (axis × angle) from the start orientation, rad." }
        velocity: { $ref: "#/components/schemas/Vec3", description: "Centroid velocity at the step, m/s." }
        angular_velocity: { $ref: "#/components/schemas/Vec3", description: "Angular velocity at the step, rad/s, world frame." }

    HistoryPage:
      type: object
      additionalProperties: false
      required: [job, trial, block, records, next_from_step, partial, attempt]
      properties:
        job: { type: string }
        trial: { type: integer, minimum: 0 }
        block: { type: string }
        records:
          type: array
          items: { $ref: "#/components/schemas/HistoryRecord" }
        next_from_step: { type: [integer, "null"], minimum: 0, description: As in EnergyPage. }
        partial: { type: boolean, description: As in EnergyPage. }
        attempt: { type: integer, minimum: 0 }

    FramePage:
      type: object
      additionalProperties: false
      required: [job, trial, step, time, partial, blocks]
      properties:
        job: { type: string }
        trial: { type: integer, minimum: 0 }
        step: { type: integer, minimum: 0, description: The history step served (the last at or before the one asked for). }
        time: { type: number, description: Its time, s. }
        partial: { type: boolean }
        blocks:
          type: array
          items:
            type: object
            additionalProperties: false
            required: [index, id, displacement, rotation, velocity]
            properties:
              index: { type: integer, minimum: 0 }
              id: { type: string }
              displacement: { $ref: "#/components/schemas/Vec3" }
              rotation: { $ref: "#/components/schemas/Vec3" }
              velocity: { $ref: "#/components/schemas/Vec3", description: "Added by slopedem: the centroid velocity at the step, m/s." }

    Vec3:
      type: array
      items: { type: number }
      minItems: 3
      maxItems: 3

    NullableVec3:
      description: A Vec3, or null for the default.
      type: [array, "null"]
      items: { type: number }
      minItems: 3
      maxItems: 3

    BlockResult:
      type: object
      additionalProperties: false
      required: [id, fixed, sliding, first_sliding_step, displacement, rotation, velocity, angular_velocity]
      properties:
        id: { type: string }
        fixed: { type: boolean }
        sliding: { type: boolean, description: The flag at the last step. }
        first_sliding_step: { type: [integer, "null"], minimum: 0 }
        displacement: { $ref: "#/components/schemas/Vec3", description: "Of the centroid, m." }
        rotation: { $ref: "#/components/schemas/Vec3", description: "Rotation vector (axis × angle), rad." }
        velocity: { $ref: "#/components/schemas/Vec3", description: m/s. }
        angular_velocity: { $ref: "#/components/schemas/Vec3", description: "rad/s, world frame." }
        initial_displacement:
          $ref: "#/components/schemas/Vec3"
          description: "Equilibrium start only: the centroid's displacement from the given geometry to the start, m (`displacement` is measured from the start)."
        initial_rotation:
          $ref: "#/components/schemas/Vec3"
          description: "Equilibrium start only: rotation vector from the given orientation to the start, rad."
        strain:
          type: array
          items: { type: number }
          minItems: 6
          maxItems: 6
          description: |
            Deformable blocks only (contract 1.1 §7; absent for rigid and fixed blocks): the
            block's mean strain [exx, eyy, ezz, eyz, exz, exy], dimensionless, world frame,
            tensor components (half the engineering shear strain), positive in extension. For a
            deformable block `displacement` and `velocity` are its centroid point's, `rotation`
            the best-fit (polar) rotation of its 25 points.

    InitialReport:
      description: |
        How the equilibrium start was found (contract 1.1 §1, `control.initial: "equilibrium"`):
        the linear static equilibrium (every LP bonded, kn·Ai and ks·Ai), then LPs beyond their
        strength opened or put at their Mohr–Coulomb limit until every LP is within it.
      type: object
      additionalProperties: false
      required: [method, residual, seconds, max_displacement, unknowns, iterations, corrections, imbalance, elastic_energy, unsupported]
      properties:
        method: { type: string, enum: [cholesky, pcg, none], description: "The linear solver; none when no system was solved (see error)." }
        residual: { type: number, minimum: 0, description: "‖K·u − f‖/‖f‖ of the linear system." }
        seconds: { type: number, minimum: 0 }
        max_displacement: { type: number, minimum: 0, description: "Largest |u| + |θ|·L from the given geometry, m." }
        unknowns: { type: integer, minimum: 0 }
        iterations: { type: integer, minimum: 0, description: PCG iterations (0 for Cholesky). }
        corrections: { type: integer, minimum: 0 }
        imbalance: { type: number, minimum: 0, description: Largest out-of-balance force at the start / the largest block load. }
        elastic_energy: { type: number, minimum: 0, description: "J." }
        unsupported: { type: array, items: { type: string }, description: Free blocks with no chain of contacts to a fixed block (they start as given). }
        admissible: { type: boolean, description: Every LP within its strength at the start. }
        open_lps: { type: integer, minimum: 0 }
        slipping_lps: { type: integer, minimum: 0 }
        rounds: { type: integer, minimum: 0 }
        sliding_blocks: { type: array, items: { type: string }, description: "Blocks the joints cannot hold: they start balanced but for their acceleration." }
        error: { type: string, description: "Why no equilibrium was found (singular or ill-conditioned system); the run starts at rest." }

    Geometry:
      type: object
      additionalProperties: false
      required: [blocks]
      description: Every block's polyhedron at set-up, world frame, m (contract 1.1 §5).
      properties:
        blocks:
          type: array
          items:
            type: object
            additionalProperties: false
            required: [id, fixed, centroid, vertices, faces]
            properties:
              id: { type: string }
              fixed: { type: boolean }
              centroid:
                description: Centre of mass (uniform density), m; the point `displacement` moves and `rotation` turns about (slopedem's addition).
                type: array
                items: { type: number }
                minItems: 3
                maxItems: 3
              vertices:
                type: array
                items: { type: array, items: { type: number }, minItems: 3, maxItems: 3 }
              faces:
                description: Vertex indices, counter-clockwise seen from outside.
                type: array
                items: { type: array, items: { type: integer, minimum: 0 }, minItems: 3 }

    BlockList:
      type: object
      additionalProperties: false
      required: [job, blocks]
      properties:
        job: { type: string }
        blocks:
          type: array
          items: { $ref: "#/components/schemas/BlockResult" }

    BlockFlag:
      type: object
      additionalProperties: false
      required: [index, id, sliding, since_step]
      properties:
        index: { type: integer, minimum: 0, description: Index in the result's block list. }
        id: { type: string }
        sliding: { type: boolean }
        since_step:
          type: [integer, "null"]
          minimum: 0
          description: Step of the last transition at or before the step asked (null - never changed).

    Slides:
      type: object
      additionalProperties: false
      required: [job, trial, step, sliding_blocks, blocks]
      properties:
        job: { type: string }
        trial: { type: integer, minimum: 0 }
        step: { type: integer, minimum: 0 }
        sliding_blocks: { type: integer, minimum: 0 }
        blocks:
          type: array
          items: { $ref: "#/components/schemas/BlockFlag" }

    Health:
      type: object
      additionalProperties: false
      required: [status, solver_version]
      properties:
        status: { const: ok }
        solver_version: { type: string }

    JointReport:
      type: object
      required: [kn, ks, pi1]
      properties:
        kn: { type: number, description: Normal stiffness per unit area, N/m³. }
        ks: { type: number, description: Shear stiffness per unit area, N/m³. }
        pi1:
          type: [number, "null"]
          description: |
            π1 = E/(L·Kn), dimensionless: for the `rock` and `infill` stiffness forms, and for a
            joint with contacts of deformable blocks (contract 1.1 §7) the mean over their
            lumped points of E/(L·Kn) with the Kn they use (the joint's, or with `indent` the
            rock layer's) and E, L of the deformable block; else null.
        friction_deg: { type: number }
        cohesion: { type: number }
        tensile_strength: { type: number }
        stiffness_form: { type: string }
        contacts: { type: integer, minimum: 0 }

    FosReport:
      type: object
      required: [factor, bracket, trials]
      properties:
        factor: { type: number }
        bracket: { type: array, items: { type: number }, minItems: 2, maxItems: 2 }
        trials:
          type: array
          items:
            type: object
            required: [factor, verdict, steps, max_displacement]
            properties:
              factor: { type: number }
              verdict: { type: string }
              steps: { type: integer, minimum: 0 }
              max_displacement: { type: number }
              wall_seconds: { type: number }
        mechanism: { type: array, items: { type: string }, description: "Blocks flagged or moved beyond failure_displacement in the shown trial." }
        shown_trial:
          type: integer
          minimum: 1
          description: "The trial (as ?trial=N) that the result's energy, blocks and mechanism describe, at a factor just above the reported one: the failed trial nearest above it in which a block moved beyond failure_displacement, when within one tolerance of the bracket's upper end, else the failed trial at the upper end, else the most reduced stable one."

    ResultSummary:
      description: The result document without `energy` and `blocks`.
      type: object
      required: [outcome, stop_reason, steps, time, dt, critical_dt, wall_seconds, joints, diagnostics]
      properties:
        label: { type: string }
        outcome: { $ref: "#/components/schemas/Outcome" }
        stop_reason: { type: string }
        steps: { type: integer, minimum: 0 }
        time: { type: number, description: Simulated time reached, s. }
        dt: { type: number, description: Time step, s. }
        critical_dt: { type: [number, "null"], description: "2/ω_max, s; null without contacts." }
        wall_seconds: { type: number }
        joints:
          type: object
          additionalProperties: { $ref: "#/components/schemas/JointReport" }
        diagnostics:
          type: object
          required: [contacts, lumped_points]
          properties:
            contacts: { type: integer, minimum: 0 }
            lumped_points: { type: integer, minimum: 0 }
            left_out: { type: array, items: { type: string } }
            warnings: { type: array, items: { type: string } }
        fos: { $ref: "#/components/schemas/FosReport" }
        initial: { $ref: "#/components/schemas/InitialReport" }
        kinematics: { $ref: "#/components/schemas/Kinematics" }
        loads:
          type: object
          description: What the scene's `loads` came to on the model (present when the scene has loads).
          required: [seismic_acceleration, forces]
          properties:
            water:
              type: object
              required: [unit_weight, wet_contacts, uplift]
              properties:
                unit_weight: { type: number, description: "N/m³" }
                wet_contacts: { type: integer, minimum: 0 }
                uplift:
                  type: object
                  description: The uplift force ∫u dA on each joint, summed over its faces, N.
                  additionalProperties: { type: number }
            seismic_acceleration: { $ref: "#/components/schemas/Vec3" }
            forces: { type: integer, minimum: 0, description: Number of applied point loads. }
        base_motion:
          type: object
          description: The base-motion record's duration and peaks (present when the scene has one).
          required: [duration, pga, pgv, pgd]
          properties:
            duration: { type: number, description: s }
            pga: { type: number, description: "m/s²" }
            pgv: { type: number, description: "m/s" }
            pgd: { type: number, description: m }
        bolts:
          type: array
          description: Every bolt at the last step.
          items:
            type: object
            required: [id, axial_force, yielded, elongation, shear_force]
            properties:
              id: { type: string }
              axial_force: { type: number, minimum: 0, description: "N, at most the capacity." }
              yielded: { type: boolean }
              elongation: { type: number, description: "m since installation (the run's start)." }
              shear_force: { type: number, minimum: 0, description: "Dowel force magnitude, N." }

    Kinematics:
      description: |
        Kinematic and limit-equilibrium check (docs/slope-form.md): Markland's tests of every
        joint orientation against every face orientation (slope form only; empty lists for
        explicit blocks), and the Hoek–Bray factor of safety (cohesion and friction, with the
        scene's water, seismic coefficient, bolts and forces) of every removable planar block
        and wedge, lowest first. Present for every scene in the slope form, dynamic or fos, and
        for explicit-block scenes with `analysis: "fos"`; with `analysis: "fos"` a warning
        compares `summary.min_factor` with the strength-reduction factor when they differ by
        more than 5%.
      type: object
      required: [faces, planes, planar, wedge, toppling, possible, blocks, summary]
      properties:
        faces:
          type: array
          description: The non-level segments of the ground profile, with dip and dip direction.
          items: { type: object }
        planes:
          type: array
          description: Every joint orientation of the slope form with its strength.
          items: { type: object }
        lateral_limits_deg: { type: object, description: "{planar: 20, toppling: 30}" }
        planar: { type: array, items: { type: object }, description: "Markland planar test per face orientation and plane: daylights, steeper_than_friction, lateral_deg, within_lateral_limit, possible." }
        wedge: { type: array, items: { type: object }, description: "Markland wedge test per face orientation and pair of planes: trend_deg, plunge_deg, daylights, steeper_than_friction, sliding_on, friction_only_factor, possible." }
        toppling: { type: array, items: { type: object }, description: "Goodman–Bray toppling test per face orientation and plane: into_face_deg, dips_into_face, goodman_bray, steep_enough, possible." }
        possible:
          type: object
          description: The joint orientations (by source label) for which each mode is kinematically possible.
          properties:
            planar: { type: array, items: { type: string } }
            wedge:
              type: array
              description: Pairs of planes forming a possible wedge.
              items: { type: array, items: { type: string }, minItems: 2, maxItems: 2 }
            toppling: { type: array, items: { type: string } }
        blocks:
          type: array
          description: Removable bodies, lowest factor first (at most 100).
          items:
            type: object
            required: [blocks, mode, factor]
            properties:
              blocks: { type: array, items: { type: string } }
              mode: { type: string, enum: [planar, wedge, falling] }
              factor: { type: number }
              factor_without_loads: { type: number, description: "The body's factor under its weight alone (present when the scene has loads and the weight alone does not lock it)." }
              friction_only_factor: { type: [number, "null"] }
              loads:
                type: object
                description: The loads on the body besides its weight, world frame, N (present when the scene has loads).
                properties:
                  water: { $ref: "#/components/schemas/Vec3" }
                  seismic: { $ref: "#/components/schemas/Vec3" }
                  bolts: { $ref: "#/components/schemas/Vec3" }
                  forces: { $ref: "#/components/schemas/Vec3" }
              surfaces: { type: array, items: { type: object } }
              volume: { type: number, description: "m³" }
              weight: { type: number, description: N }
              direction: { type: object, description: "trend_deg, plunge_deg of the sliding direction" }
              driving_force: { type: number }
              cohesive_force: { type: number }
              frictional_force: { type: number }
        summary:
          type: [object, "null"]
          description: Null when the slope could not be generated (see `error`).
          properties:
            free_blocks: { type: integer }
            bodies: { type: integer }
            removable: { type: integer }
            planar: { type: integer }
            wedge: { type: integer }
            falling: { type: integer }
            listed: { type: integer }
            min_factor:
              type: [object, "null"]
              properties:
                factor: { type: number }
                factor_without_loads: { type: number }
                blocks: { type: array, items: { type: string } }
                mode: { type: string }
        error: { type: string, description: Present only when the slope could not be generated. }

    Slope:
      description: |
        The slope form (contract section 1, "Slope form"; docs/slope-form.md): instead of
        `blocks`, a domain box cut by a ground profile and joint planes into convex blocks.
        Faces of construction cuts are bonded with the `intact` joint; a face of a joint set is
        a joint with probability `persistence` (seeded), else intact. Blocks touching the fixed
        boundaries are fixed; slivers below `min_block_volume` or above `max_aspect_ratio` are
        merged into a neighbour or dropped, with a warning. `diagnostics.generated` reports the
        counts, volume range, worst aspect ratio, smallest edge and realised persistence.

        At submit only the types, the required fields and the joint and material names are
        checked; the ranges given in the descriptions (dips in [0, 90], spacing > 0,
        persistence in [0, 1], a domain with max > min, a surface with increasing x) are
        checked when the job sets up, and a violation ends the job `failed` with the field
        named.
      type: object
      additionalProperties: false
      required: [domain, surface, material, intact]
      properties:
        domain:
          type: object
          additionalProperties: false
          required: [min, max]
          properties:
            min: { $ref: "#/components/schemas/Vec3" }
            max: { $ref: "#/components/schemas/Vec3" }
        surface:
          type: array
          description: Ground profile (x, z) with increasing x (at least 2 points), extruded along y; m.
          items: { type: array, items: { type: number }, minItems: 2, maxItems: 2 }
        material: { type: string }
        joint_sets:
          type: array
          items:
            type: object
            additionalProperties: false
            required: [dip_deg, dip_direction_deg, spacing, joint]
            properties:
              dip_deg: { type: number, description: "Degrees, 0 to 90." }
              dip_direction_deg: { type: number, description: "Degrees clockwise from north (+y)." }
              spacing: { type: number, description: "m, > 0." }
              origin: { $ref: "#/components/schemas/Vec3" }
              persistence: { type: number, default: 1, description: "0 to 1." }
              joint: { type: string }
        planes:
          type: array
          items:
            type: object
            additionalProperties: false
            required: [dip_deg, dip_direction_deg, through, joint]
            properties:
              dip_deg: { type: number, description: "Degrees, 0 to 90." }
              dip_direction_deg: { type: number }
              through: { $ref: "#/components/schemas/Vec3" }
              joint: { type: string }
        fixed:
          type: object
          additionalProperties: false
          properties:
            bottom: { type: boolean, description: "Fix blocks touching z = min." }
            back: { type: boolean, description: "Fix blocks touching the x end under the highest ground." }
            sides: { type: boolean, description: "Fix blocks touching y = min and y = max." }
        intact: { type: string, description: Joint of the construction cuts and non-persistent faces. }
        seed: { type: integer, minimum: 0, maximum: 18446744073709551615, description: Seed of the persistence draws. }
        min_block_volume: { type: [number, "null"], description: "Sliver threshold, m³, > 0 (default 1e-3 × (smallest spacing)³)." }
        max_aspect_ratio: { type: [number, "null"], description: "Sliver threshold, ≥ 1 (default 100)." }
        max_blocks: { type: [integer, "null"], minimum: 0, maximum: 18446744073709551615, description: "Reject a scene that would cut into more blocks (default 1,000,000)." }
        x_azimuth_deg: { type: [number, "null"], description: "Azimuth of the profile's x axis (default 90: x east)." }

    ResultDoc:
      description: The result document (contract section 2).
      allOf:
        - $ref: "#/components/schemas/ResultSummary"
        - type: object
          required: [energy, blocks]
          properties:
            energy:
              type: array
              items: { $ref: "#/components/schemas/EnergyRecord" }
            blocks:
              type: array
              items: { $ref: "#/components/schemas/BlockResult" }
            histories:
              type: object
              description: "`slopedem run` only: block histories by id (`control.history`); the service serves them from /history."
              additionalProperties:
                type: array
                items: { $ref: "#/components/schemas/HistoryRecord" }

    Scene:
      description: |
        The scene document, version 1 (contract section 1). Every constraint written here is
        enforced at submit (a violation is 400 for a wrong JSON type, 422 otherwise), and
        unknown fields are rejected. The server checks more than a schema can say, also at
        submit (422 naming the field): exactly one of `blocks` and `slope` is given, and each
        block gives exactly one of `box` and `polyhedron`; names used by blocks, contacts and the slope exist in
        `materials` and `joints`; block ids are unique and at most 256 bytes (the label 1024
        bytes); a joint gives exactly one stiffness form (`kn`+`ks`, `wave`, `rock` or
        `infill`); a box's rotation axis is not zero; a polyhedron is closed, convex, wound
        outward and of positive volume; a density and every block's mass and principal
        inertia are normal (not subnormal) floating-point numbers; not every block is fixed;
        `control.fos.max` > `control.fos.min`; `stop.tolerance` (mode `nonsliding_energy`) or
        `stop.epsilon` (mode `relative_change`) is > 0; `lp_refine` is 0 with `corner_midpoint`.
      type: object
      additionalProperties: false
      required: [version, gravity, materials, joints, control]
      properties:
        version: { const: 1 }
        label: { type: string, maxLength: 1024 }
        gravity: { $ref: "#/components/schemas/Vec3", description: "m/s²." }
        materials:
          type: object
          minProperties: 1
          propertyNames: { maxLength: 256 }
          additionalProperties:
            type: object
            additionalProperties: false
            required: [density]
            properties:
              density: { type: number, exclusiveMinimum: 0, description: "kg/m³" }
        joints:
          type: object
          minProperties: 1
          propertyNames: { maxLength: 256 }
          additionalProperties: { $ref: "#/components/schemas/Joint" }
        blocks:
          type: [array, "null"]
          minItems: 1
          items: { $ref: "#/components/schemas/BlockSpec" }
        slope:
          description: The slope form; null or absent when `blocks` is given.
          anyOf:
            - { $ref: "#/components/schemas/Slope" }
            - { type: "null" }
        loads:
          anyOf:
            - { $ref: "#/components/schemas/Loads" }
            - { type: "null" }
        contacts:
          type: object
          additionalProperties: false
          properties:
            joint: { type: string, description: "Default joint (default `default`)." }
            tolerance: { type: number, minimum: 0, description: "Coplanarity tolerance, m (default 1e-6)." }
            max_gap: { type: number, minimum: 0, description: "m (default 0)." }
            pairs:
              type: array
              items:
                type: object
                additionalProperties: false
                required: [a, b, joint]
                properties:
                  a: { type: string }
                  b: { type: string }
                  joint: { type: string }
            lp_rule: { type: string, enum: [triangle_centroid, corner_midpoint] }
            lp_refine: { type: integer, minimum: 0, maximum: 5 }
        control:
          type: object
          additionalProperties: false
          required: [duration]
          properties:
            duration: { type: number, exclusiveMinimum: 0, description: "Simulated seconds." }
            max_steps: { type: integer, minimum: 1, maximum: 18446744073709551615 }
            dt: { type: [number, "null"], exclusiveMinimum: 0, description: "Fixed step, s; null: automatic." }
            dt_factor: { type: number, exclusiveMinimum: 0, maximum: 0.3 }
            damping:
              type: object
              additionalProperties: false
              properties:
                mass: { type: number, minimum: 0, maximum: 10 }
                contact: { type: number, minimum: 0, maximum: 1 }
            stop:
              type: object
              additionalProperties: false
              properties:
                mode: { type: string, enum: [none, nonsliding_energy, relative_change] }
                tolerance: { type: number }
                epsilon: { type: number }
                min_steps: { type: integer, minimum: 0, maximum: 18446744073709551615 }
            record_every: { type: integer, minimum: 1, maximum: 18446744073709551615 }
            rotation: { type: boolean }
            analysis: { type: string, enum: [dynamic, fos] }
            fos:
              type: [object, "null"]
              additionalProperties: false
              properties:
                tolerance: { type: number, exclusiveMinimum: 0 }
                min: { type: number, exclusiveMinimum: 0 }
                max: { type: number, exclusiveMinimum: 0 }
                max_trials: { type: integer, minimum: 2, maximum: 4294967295 }
                failure_displacement: { type: number, exclusiveMinimum: 0 }
            max_wall_seconds:
              type: [number, "null"]
              exclusiveMinimum: 0
              description: Wall-time limit for this job, s; the smaller of this and `--max-job-seconds` applies.
            initial:
              type: [string, "null"]
              enum: [at_rest, equilibrium, null]
              description: |
                The start (contract 1.1 §1): at_rest (version 1: springs unloaded, gravity on at
                once) or equilibrium (the static equilibrium within the joints' strength).
                Default: at_rest for a scene with deformable blocks (which reject equilibrium
                at `control.initial`), else equilibrium for slope scenes, analysis fos and
                base motion, at_rest otherwise.
            history:
              type: [object, "null"]
              additionalProperties: false
              required: [blocks]
              description: |
                Block histories (contract 1.1 §4): the listed blocks' states every `every`-th
                step (default `record_every`) and at the first and last step, served by
                `/history` and (for "all") `/frames`; `slopedem run` writes them in the result's
                `histories`. Bounded by `--max-job-history-records` (blocks × (ceil(steps /
                every) + 2), times `fos.max_trials` + 1 for a search): with `control.dt` given
                the bound is checked at submit (422 naming `control.history`), with the
                automatic time step right after set-up (the job ends failed, naming it).
              properties:
                blocks:
                  description: Block ids (each once), "free" (every free block) or "all" (every block, fixed ones as zeros).
                  oneOf:
                    - { type: string, enum: [all, free] }
                    - { type: array, minItems: 1, maxItems: 100000, items: { type: string } }
                every: { type: integer, minimum: 1, maximum: 18446744073709551615 }

    Loads:
      description: |
        Static loads besides gravity (contract 1.1 §2; README "Loads"). Checked at submit
        beyond the schema (422 naming the field): water needs gravity along −z and exactly one
        of `level` and `profile`; a horizontal seismic coefficient needs `direction_deg` with
        explicit blocks (the slope form defaults to out of the slope); a force's block exists and
        is free; a bolt's id is unique, its pretension at most its capacity, a dowel stiffness
        comes with a capacity, and each end lies in exactly one block, the two in different
        blocks (for the slope form's generated blocks, at set-up).
      type: object
      additionalProperties: false
      properties:
        water:
          type: [object, "null"]
          additionalProperties: false
          properties:
            unit_weight: { type: number, exclusiveMinimum: 0, description: "N/m³ (default 9810)." }
            level: { type: [number, "null"], description: "Phreatic elevation H, m." }
            profile:
              type: [array, "null"]
              minItems: 1
              description: "[[x, z], ...], x strictly increasing; in the slope form x is the profile's own x."
              items: { type: array, items: { type: number }, minItems: 2, maxItems: 2 }
        seismic:
          type: [object, "null"]
          additionalProperties: false
          properties:
            horizontal: { type: number, description: "k_h (default 0)." }
            direction_deg: { type: [number, "null"], description: "Azimuth, clockwise from +y." }
            vertical: { type: number, description: "k_v, upward (default 0)." }
        forces:
          type: array
          maxItems: 100000
          items:
            type: object
            additionalProperties: false
            required: [block, force]
            properties:
              block: { type: string }
              force: { $ref: "#/components/schemas/Vec3" }
              point: { anyOf: [{ $ref: "#/components/schemas/Vec3" }, { type: "null" }] }
        base_motion:
          type: [object, "null"]
          description: |
            The rigid base's acceleration record (contract 1.1 §3): samples × scale, linear
            between samples, zero after the end; results are relative to the base. At most
            1,000,000 samples per component; rejected with `analysis: "fos"`. The command line
            also reads a component from a text file (`slopedem run --record x=FILE`: one value
            per line or time,accel CSV); the service takes the samples in the scene.
          additionalProperties: false
          required: [dt, acceleration]
          properties:
            dt: { type: number, exclusiveMinimum: 0, description: "Sample spacing, s." }
            scale: { type: number, description: "Factor on every sample (default 1; 9.81 for samples in g)." }
            acceleration:
              type: object
              additionalProperties: false
              properties:
                x: { type: array, maxItems: 1000000, items: { type: number } }
                y: { type: array, maxItems: 1000000, items: { type: number } }
                z: { type: array, maxItems: 1000000, items: { type: number } }
        bolts:
          type: array
          maxItems: 2000
          items:
            type: object
            additionalProperties: false
            required: [id, head, anchor, stiffness, capacity]
            properties:
              id: { type: string, minLength: 1 }
              head: { $ref: "#/components/schemas/Vec3" }
              anchor: { $ref: "#/components/schemas/Vec3" }
              stiffness: { type: number, exclusiveMinimum: 0, description: "N/m" }
              capacity: { type: number, exclusiveMinimum: 0, description: "N; strength reduction leaves it alone." }
              pretension: { type: number, minimum: 0, description: "N (default 0)." }
              shear_stiffness: { type: number, minimum: 0, description: "Dowel, N/m (default 0)." }
              shear_capacity: { type: number, minimum: 0, description: "Dowel, N (default 0)." }

    Joint:
      type: object
      additionalProperties: false
      required: [friction_deg]
      properties:
        friction_deg: { type: number, minimum: 0, exclusiveMaximum: 90 }
        cohesion: { type: number, minimum: 0, description: "Pa (default 0)." }
        tensile_strength: { type: number, minimum: 0, description: "Pa (default 0)." }
        kn: { type: [number, "null"], exclusiveMinimum: 0, description: "N/m³, with ks." }
        ks: { type: [number, "null"], minimum: 0, description: "N/m³, with kn." }
        drained: { type: boolean, description: "Keeps the joint's faces dry under `loads.water` (default false)." }
        wave:
          type: [object, "null"]
          additionalProperties: false
          required: [vp, vs, block_size]
          properties:
            vp: { type: number, exclusiveMinimum: 0 }
            vs: { type: number, minimum: 0 }
            block_size: { type: number, exclusiveMinimum: 0 }
        rock:
          type: [object, "null"]
          additionalProperties: false
          required: [young, block_size, joint_kn, ks_ratio]
          properties:
            young: { type: number, exclusiveMinimum: 0 }
            block_size: { type: number, exclusiveMinimum: 0 }
            joint_kn: { type: number, exclusiveMinimum: 0 }
            ks_ratio: { type: number, minimum: 0 }
        infill:
          type: [object, "null"]
          additionalProperties: false
          required: [young, infill_young, infill_thickness, block_size, ks_ratio]
          properties:
            young: { type: number, exclusiveMinimum: 0 }
            infill_young: { type: number, exclusiveMinimum: 0 }
            infill_thickness: { type: number, exclusiveMinimum: 0 }
            block_size: { type: number, exclusiveMinimum: 0 }
            ks_ratio: { type: number, minimum: 0 }

    BlockSpec:
      type: object
      additionalProperties: false
      required: [id, material]
      properties:
        id: { type: string, minLength: 1, maxLength: 256 }
        material: { type: string }
        fixed: { type: boolean }
        box:
          type: [object, "null"]
          additionalProperties: false
          required: [center, size]
          properties:
            center: { $ref: "#/components/schemas/Vec3" }
            size:
              type: array
              items: { type: number, exclusiveMinimum: 0 }
              minItems: 3
              maxItems: 3
            rotation:
              type: [object, "null"]
              additionalProperties: false
              required: [axis, angle_deg]
              properties:
                axis: { $ref: "#/components/schemas/Vec3" }
                angle_deg: { type: number }
        polyhedron:
          type: [object, "null"]
          additionalProperties: false
          required: [vertices, faces]
          properties:
            vertices: { type: array, items: { $ref: "#/components/schemas/Vec3" } }
            faces:
              type: array
              items: { type: array, items: { type: integer, minimum: 0 } }
        velocity: { $ref: "#/components/schemas/NullableVec3" }
        angular_velocity: { $ref: "#/components/schemas/NullableVec3" }
        deformable:
          type: [object, "null"]
          additionalProperties: false
          required: [young, poisson]
          description: |
            Makes the block deformable (contract 1.1 §7): the seed's BPEC 25-point system, the
            centroid and 4 lumped points per face, with internal springs that deform as an
            isotropic continuum of `young` and `poisson` would under uniform face tractions.
            Free `box` blocks only: on a fixed block or a `polyhedron` it is rejected at
            `blocks[i].deformable`. Not combined yet with `control.initial: "equilibrium"`,
            `loads.water`, `loads.forces` on this block, or a bolt with an end in it (each
            rejected at its path). Two deformable blocks in contact must share whole faces
            (their lumped points opposite), else the scene is rejected at
            `blocks[i].deformable`. Absent or null: the block is rigid.
          properties:
            young:
              type: number
              exclusiveMinimum: 0
              description: Young's modulus E of the rock, Pa.
            poisson:
              type: number
              minimum: 0
              exclusiveMaximum: 0.5
              description: Poisson's ratio ν, 0 ≤ ν < 0.5 (G = E/(2(1 + ν))).
            indent:
              type: number
              minimum: 0
              maximum: 0.18
              default: 0
              description: |
                Indentation η of the lumped points toward the centroid (seed Fig. 7),
                dimensionless, 0 to 0.18, default 0 (the points on the faces). With η > 0 the
                joint's kn and ks are replaced by the rock layer between the indented points:
                each deformable side adds η·L/(2E) (shear η·L/(2G)) of compliance, L the
                block's size across the face, so two blocks of one rock give Kn = E/(η·L).

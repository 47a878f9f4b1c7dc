# slopedem REST service. Build: docker build -t slopedem .
# Run:   docker run -p 8080:8080 -v slopedem-data:/data slopedem

FROM rust:1-bookworm AS builder
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin slopedem

FROM debian:bookworm-slim
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates curl \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --user-group --home-dir /data --shell /usr/sbin/nologin slopedem \
    && mkdir -p /data \
    && chown slopedem:slopedem /data
COPY --from=builder /src/target/release/slopedem /usr/local/bin/slopedem
USER slopedem
WORKDIR /data
ENV SLOPEDEM_DB=/data/slopedem.db
VOLUME ["/data"]
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=3s --start-period=5s --retries=3 \
    CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
STOPSIGNAL SIGTERM
CMD ["slopedem", "serve", "--bind", "0.0.0.0:8080"]

-- wrk script of bench_service.py: GET /jobs/{id} for ids drawn at random from ID_FILE (one per line);
-- done() prints one JSON line of the latency percentiles (milliseconds).
local paths = {}
for line in io.lines(os.getenv("ID_FILE")) do
  if #line > 0 then
    paths[#paths + 1] = "/jobs/" .. line
  end
end
math.randomseed(1)

request = function()
  return wrk.format("GET", paths[math.random(#paths)])
end

done = function(summary, latency, requests)
  io.write(string.format(
    '{"requests": %d, "non2xx": %d, "socket_errors": %d, "p50_ms": %.3f, "p90_ms": %.3f, "p99_ms": %.3f, ' ..
    '"max_ms": %.3f, "duration_s": %.3f}\n',
    summary.requests, summary.errors.status, summary.errors.connect + summary.errors.read + summary.errors.write +
    summary.errors.timeout, latency:percentile(50) / 1000, latency:percentile(90) / 1000,
    latency:percentile(99) / 1000, latency.max / 1000, summary.duration / 1e6))
end

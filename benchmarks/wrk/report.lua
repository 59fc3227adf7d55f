-- Shared by submit.lua and poll.lua (loaded with dofile from WRK_SCRIPTS): wrk's done() callback, which
-- prints one JSON line of the run's counts and latency percentiles (milliseconds) for bench_service.py.
done = function(summary, latency, requests)
  local e = summary.errors
  io.write(string.format(
    '{"requests": %d, "non2xx": %d, "socket_errors": %d, "p50_ms": %.3f, "p90_ms": %.3f, "p99_ms": %.3f, ' ..
    '"max_ms": %.3f, "duration_s": %.3f}\n',
    summary.requests, e.status, e.connect + e.read + e.write + e.timeout, latency:percentile(50) / 1000,
    latency:percentile(90) / 1000, latency:percentile(99) / 1000, latency.max / 1000, summary.duration / 1e6))
end

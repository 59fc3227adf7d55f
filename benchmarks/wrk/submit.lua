-- wrk script of bench_service.py: POST the same execution body (BODY_FILE) with a fresh Idempotency-Key
-- (KEY_PREFIX-n) per request; one line per response into OUT_FILE ("201 <jobID>" or "<status> -"); stops
-- after LIMIT responses (requests then in flight are cut off: the caller counts the answered ones only);
-- report.lua prints the summary.
local f = assert(io.open(os.getenv("BODY_FILE"), "rb"))
local body = f:read("*a")
f:close()
local prefix = os.getenv("KEY_PREFIX") or "bench"
local limit = tonumber(os.getenv("LIMIT") or "0")
local out = assert(io.open(os.getenv("OUT_FILE"), "a"))
out:setvbuf("line")
local sent = 0
local answered = 0

request = function()
  sent = sent + 1
  local headers = {["Content-Type"] = "application/json", ["Idempotency-Key"] = prefix .. "-" .. sent}
  return wrk.format("POST", "/processes/plan-search/execution", headers, body)
end

response = function(status, headers, resp)
  local id = status == 201 and resp:match('"jobID"%s*:%s*"([^"]+)"') or "-"
  out:write(status, " ", id, "\n")
  answered = answered + 1
  if limit > 0 and answered >= limit then
    wrk.thread:stop()
  end
end

dofile(os.getenv("WRK_SCRIPTS") .. "/report.lua")

-- wrk script of bench_service.py: GET /jobs/{id} for ids drawn at random from ID_FILE (one per line);
-- report.lua prints the summary.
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

dofile(os.getenv("WRK_SCRIPTS") .. "/report.lua")

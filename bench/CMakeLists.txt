# Benchmarks: Google Benchmark programs and plain programs for callgrind. Never run by ctest.
find_package(benchmark REQUIRED)
function(flatrate_add_bench name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE flatrate::flatrate ${ARGN})
  target_compile_definitions(${name} PRIVATE
    FLATRATE_MODELS_DIR="${PROJECT_SOURCE_DIR}/examples/models")
  flatrate_warnings(${name})
  flatrate_use_instances(${name})
endfunction()

# --- trajectory (issue 3) ---
flatrate_add_bench(trajectory_bench trajectory_bench.cpp benchmark::benchmark)
# C ABI plan cost (issue 12, part 4): a plain C program for callgrind
add_executable(c_api_plan_cost c_api_plan_cost.c)
target_link_libraries(c_api_plan_cost PRIVATE flatrate::c m)
# --- controller (issue 4) ---
# step_cost: plain program for callgrind (scripts/callgrind-step-cost); controller_bench: ns/step.
flatrate_add_bench(step_cost step_cost.cpp flatrate::urdf)
flatrate_add_bench(controller_bench controller_bench.cpp flatrate::urdf benchmark::benchmark)
# --- autopilot (issue 9): instructions per tick with callgrind (scripts/callgrind-autopilot) ---
flatrate_add_bench(autopilot_cost autopilot_cost.cpp flatrate::urdf)
# --- plant (issue 5) ---
if(TARGET flatrate::plant)
  flatrate_add_bench(plant_bench plant_bench.cpp flatrate::plant benchmark::benchmark)
  # --- identification targets over seeded plant flights (issue 11): a plain program ---
  flatrate_add_bench(identify_bench identify_bench.cpp flatrate::fit flatrate::plant)
endif()

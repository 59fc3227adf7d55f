"""The JSON schema of a plan's ``metrics`` output (the document itself: :mod:`planner.report`).

:data:`METRICS_SCHEMA` describes what :func:`planner.report.plan_metrics` returns, plus the two members a
``plan-search`` job adds: ``prior`` (what the information map was built from) and ``no_go`` (the
planner's no-go report).
"""

from __future__ import annotations

from typing import Any

from planner.spec import OBJECTIVES

DETECTION_SCHEMA: dict[str, Any] = {
    "type": "object",
    "description": "detection of targets drawn from the information map (planner.evaluate_plan)",
    "properties": {
        "t_s": {"type": "array", "items": {"type": "number"}, "description": "seconds from the start"},
        "pos": {
            "type": "array",
            "items": {"type": "number", "minimum": 0, "maximum": 1},
            "description": "probability of success POS(t): expected share of targets detected by t_s",
        },
        "time_to_detect_s": {
            "type": "number",
            "description": "expected time to the first detection, undetected targets counted at the horizon (s)",
        },
        "detected_25": {"type": "number", "description": "share detected by 25% of the horizon (0..1)"},
        "detected_50": {"type": "number", "description": "share detected by half the horizon (0..1)"},
        "detected_100": {"type": "number", "description": "share detected by the horizon (0..1)"},
        "horizon_s": {"type": "number"},
        "n_targets": {"type": "integer"},
        "sensor_model": {
            "type": "array",
            "description": "per robot type: sensor, detection radius (m) and detection probability per sample; "
            "a camera's altitude, GSD, swath and pixels on the target (null for other sensors)",
            "items": {
                "type": "object",
                "properties": {
                    "type": {"type": "string", "description": "team entry name"},
                    "model": {"type": "string", "description": "sensor model: point, gaussian, camera"},
                    "altitude_m": {
                        "type": ["number", "null"],
                        "description": "camera altitude above the ground (m): fixed, or chosen in the range",
                    },
                    "altitude_range_m": {
                        "type": "array",
                        "items": {"type": "number"},
                        "description": "[min, max] (m) the planner chose altitude_m in (a camera given a range)",
                    },
                    "gsd_m": {"type": ["number", "null"], "description": "ground sample distance (m per pixel)"},
                    "swath_m": {"type": ["number", "null"], "description": "2 h tan(hfov / 2): ground width (m)"},
                    "pixels_on_target": {
                        "type": ["number", "null"],
                        "description": "target_size_m / gsd_m: pixels across the target",
                    },
                    "radius_m": {"type": "number", "description": "radius of the disc a sample sees (m)"},
                    "detection_prob": {"type": "number", "description": "detection probability per sample"},
                    "sweep_width_m": {
                        "type": "number",
                        "description": "effective sweep width of a full-speed pass (m): track spacing of a sweep",
                    },
                },
            },
        },
    },
}

SEPARATION_SCHEMA: dict[str, Any] = {
    "type": "object",
    "description": "deconfliction of the aerial robots (planner.separation): staggered launches from shared "
    "launch points and altitude layers where paths meet; the closest approach over every sample time",
    "properties": {
        "min_m": {
            "type": ["number", "null"],
            "description": "smallest horizontal distance (m) of two aerial robots flying at once within "
            "vertical_separation_m of each other's altitude (null: no such pair)",
        },
        "pair": {
            "type": ["array", "null"],
            "items": {"type": "integer"},
            "description": "robot indices (team order) of min_m",
        },
        "t_s": {"type": ["number", "null"], "description": "seconds from the mission start of min_m"},
        "violations": {
            "type": "integer",
            "minimum": 0,
            "description": "(pair, sample time) closer than separation_m horizontally within one altitude band",
        },
        "min_horizontal_m": {
            "type": ["number", "null"],
            "description": "closest horizontal approach of two aerial robots at any altitudes (m)",
        },
        "min_horizontal_pair": {"type": ["array", "null"], "items": {"type": "integer"}},
        "min_horizontal_t_s": {"type": ["number", "null"]},
        "separation_m": {"type": "number", "description": "options.separation_m"},
        "vertical_separation_m": {"type": "number", "description": "options.vertical_separation_m"},
        "altitude_m": {
            "type": "array",
            "items": {"type": "number"},
            "description": "per robot (team order): mission altitude above its start (m)",
        },
        "launch_delay_s": {
            "type": "array",
            "items": {"type": "number"},
            "description": "per robot (team order): seconds after the mission start it takes off",
        },
    },
    "required": ["min_m", "pair", "t_s", "violations"],
}

METRICS_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "objective": {"type": "string", "enum": list(OBJECTIVES), "description": "what the plan minimised"},
        "n_coefficients": {"type": "integer", "description": "K the plan used ('auto' resolved)"},
        "ergodic_metric": {"type": "number"},
        "ergodic_metric_single_random": {"type": ["number", "null"]},
        "ergodic_metric_normalized": {
            "type": "number",
            "description": "ergodic_metric x width x height (m^2): the same plan's metric on the unit square",
        },
        "coverage": {"type": "object", "description": "planner.evaluate_plan: coverage over time"},
        "cut": {
            "type": "array",
            "items": {"type": "string"},
            "description": "optional parts left out so that the job ends within its time bound (the "
            "options.time_budget_s or the server's): baselines, IAMSAR patterns, the PDF briefing; empty when "
            "nothing was",
        },
        "detection": DETECTION_SCHEMA,
        "separation": SEPARATION_SCHEMA,
        "elevation": {
            "type": "object",
            "description": "with inputs.elevation: each robot's home altitude sampled from the DEM / DSM at its start",
            "properties": {
                "home_amsl_m": {
                    "type": "array",
                    "items": {"type": "number"},
                    "description": "per robot (team order): metres above mean sea level (0 where missing)",
                },
                "missing": {
                    "type": "array",
                    "items": {"type": "integer"},
                    "description": "robots whose start is outside the raster or on nodata",
                },
            },
        },
        "no_go": {
            "type": "object",
            "description": "the planner's no-go report: zones, dropped_mass (information closed to every type), "
            "reachable_mass per type",
        },
        "searched": {
            "type": "object",
            "description": "with inputs.searched or replan_from: the effort already spent, on the prior",
            "properties": {
                "probability_searched": {
                    "type": "number",
                    "minimum": 0,
                    "maximum": 1,
                    "description": "probability that the effort already spent would have found the person (1 minus "
                    "the posterior's normaliser)",
                },
                "features": {
                    "type": "array",
                    "description": "per searched entry: index, feature (input feature index), kind (track, area), "
                    "name, robot_type / samples (tracks) or pod (areas), probability (what it alone would have "
                    "found) and share (found by it and by none listed before: the shares sum to "
                    "probability_searched)",
                    "items": {"type": "object"},
                },
            },
        },
        "detection_cumulative": {
            "type": "object",
            "description": "POS(t) of the whole search so far plus this plan, on the prior: s + (1 - s) POS_plan(t)",
            "properties": {
                "t_s": {"type": "array", "items": {"type": "number"}, "description": "seconds from this plan's start"},
                "pos": {"type": "array", "items": {"type": "number", "minimum": 0, "maximum": 1}},
                "probability_searched": {"type": "number"},
                "detected_100": {"type": "number"},
            },
        },
        "prior": {
            "enum": ["damage", "buildings", "uniform"],
            "description": "what the information map was built from: damage classes, unlabelled buildings, uniform",
        },
        "baselines": {
            "type": "object",
            "description": "single_random (ergodic objective, small budget), lawnmower (sweep of the 90%-mass "
            "box from the plan's starts) and pattern (the best IAMSAR pattern from the plan's starts, by expected "
            "time to detect; method names it): method, status, ergodic_metric, detection",
            "additionalProperties": {
                "type": "object",
                "properties": {
                    "method": {"type": "string"},
                    "status": {"type": "string"},
                    "ergodic_metric": {"type": "number"},
                    "wall_s": {"type": "number"},
                    "detection": DETECTION_SCHEMA,
                    "patterns": {
                        "type": "object",
                        "description": "baseline pattern only: each IAMSAR pattern's expected time to detect "
                        "(s), null for a pattern whose plan failed",
                        "additionalProperties": {"type": ["number", "null"]},
                    },
                },
            },
        },
    },
}

$schema: "https://json-schema.org/draft/2020-12/schema"
title: sequence sheet row (sequences.tsv)
description: >
  One row per sequence. Frame indices in contacts and skills count synchronised
  frames (index 0 is the sync instant).
type: object
required: [scene, sequence, indoor, v1_start, v2_start, failed, contacts, skills]
additionalProperties: false
properties:
  scene: {type: string, pattern: "^[A-Za-z0-9_][A-Za-z0-9_.-]*$"}
  sequence: {type: string, pattern: "^[A-Za-z0-9_][A-Za-z0-9_.-]*$"}
  indoor: {type: boolean}
  v1_start: {type: ["integer", "null"], minimum: 0, description: "frame where the sync cue vanishes in view 1; empty = not annotated"}
  v2_start: {type: ["integer", "null"], minimum: 0}
  failed: {type: boolean}
  contacts:
    description: >
      Contact frames: where the performer stood on a marker (or a surveyed point). Each is
      [frame, marker_id], [frame, [x, y, z]], either with a third element naming the foot
      on the marker ([frame, marker_id, "left"]), or an object {frame, marker or point, foot}.
      foot: both (default: the marker is between both feet, the paper's protocol), left or
      right (that foot alone stands on it).
    type: array
    items:
      if: {type: array}
      then:
        prefixItems:
          - {type: integer, minimum: 0}
          - oneOf:
              - {type: integer, minimum: 0}
              - {type: array, items: {type: number}, minItems: 3, maxItems: 3}
          - {enum: [both, left, right]}
        minItems: 2
        maxItems: 3
      else:
        type: object
        required: [frame]
        additionalProperties: false
        properties:
          frame: {type: integer, minimum: 0}
          marker: {type: integer, minimum: 0}
          point: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
          foot: {enum: [both, left, right]}
        oneOf:
          - required: [marker]
          - required: [point]
  skills:
    type: array
    items:
      type: array
      prefixItems:
        - {type: integer, minimum: 0}
        - {type: integer, minimum: 0}
        - {enum: [follow, sit, climb, lie, prone, support]}
      minItems: 3
      maxItems: 3

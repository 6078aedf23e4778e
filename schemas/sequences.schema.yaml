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
    type: array
    items:
      type: array
      prefixItems:
        - {type: integer, minimum: 0}
        - oneOf:
            - {type: integer, minimum: 0}
            - {type: array, items: {type: number}, minItems: 3, maxItems: 3}
      minItems: 2
      maxItems: 2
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

$schema: "https://json-schema.org/draft/2020-12/schema"
title: contact marker row (markers.tsv)
description: A contact marker's position in the scene world (metres, Z up).
type: object
required: [scene, id, x, y, z]
additionalProperties: false
properties:
  scene: {type: string, pattern: "^[A-Za-z0-9_][A-Za-z0-9_.-]*$"}
  id: {type: integer, minimum: 0}
  x: {type: number}
  y: {type: number}
  z: {type: number}

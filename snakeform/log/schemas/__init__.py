"""JSON schemas of the messages snakeform records (:mod:`.catalogue`: by name), and builders of
payloads that match them (:mod:`.payloads`).

Two families:

- ``foxglove.*``: written from Foxglove's own JSON schemas (github.com/foxglove/schemas,
  ``schemas/jsonschema``) with the same titles, field names, types and enum values, so that
  Foxglove Studio recognises and renders the topics. They are inlined (no ``$ref``), as
  Foxglove's are. Ours are stricter in two harmless ways: sub-objects list their fields as
  ``required`` and refuse unknown keys (``additionalProperties: false``), which turns a misspelt
  field into a validation failure in the tests instead of a silently empty panel.
- ``snakeform.*``: what Foxglove has no schema for (ground truth, camera detections, controller
  internals, commands, state-machine events).

Every message schema with a top-level ``timestamp`` uses Foxglove's time shape ``{sec, nsec}``
(non-negative integers, nsec < 1e9). ``foxglove.FrameTransforms`` and ``foxglove.SceneUpdate``
carry their timestamps per transform and per entity, as in Foxglove.

Strict JSON: numbers are finite, and no field is ever ``null`` (the open-source Foxglove
viewers cannot type a nullable field: :mod:`.viewer`). A field that may be absent (no obstacle,
predecessor not visible, ...) is left out of the message and out of its schema's ``required``
(:func:`.payloads.present`, :func:`.payloads.finite_or_none`); orjson writes NaN and +-Infinity
as ``null``, which fails validation. Readers take a ``null`` that older logs wrote as absent.

Schemas are built on demand by pure functions (cached); nothing is computed at import.
"""

# Redocly CLI configuration for api/openapi.json, used by scripts/lint-openapi.sh.
extends:
  - recommended
rules:
  # Raised from warning to error: the request examples are POSTed to the real server by a test,
  # so an example that breaks its own schema is a broken contract, not a style issue.
  no-invalid-media-type-examples:
    severity: error
    allowAdditionalProperties: false
  # Off because it is wrong for this API's operations endpoints: GET /healthz, /readyz, /metrics
  # and /openapi.json take no parameters and no body, so no client error can be answered to them
  # (a wrong method is 405 for every path, not a per-operation answer). Every other operation lists
  # its 4xx answers.
  operation-4xx-response: off

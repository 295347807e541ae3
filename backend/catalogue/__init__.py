"""The API's read-only catalogue endpoints: what a run can be (`GET /api/catalogue`,
`/api/presets`), the gait library (`/api/controllers`) and the human reference bands. The data
is the `catalogue` package's; this package only serves it."""

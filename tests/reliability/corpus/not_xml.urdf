this is not XML: <robot name='mini'
  <link name="vehicle">

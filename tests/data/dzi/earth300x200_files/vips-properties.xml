<?xml version="1.0"?>
<image xmlns="http://www.vips.ecs.soton.ac.uk//dzsave" date="2026-12-16T01:35:12.125892Z" version="8.14.1">
  <properties>
    <property>
      <name>width</name>
      <value type="gint">300</value>
    </property>
    <property>
      <name>height</name>
      <value type="gint">200</value>
    </property>
    <property>
      <name>bands</name>
      <value type="gint">3</value>
    </property>
    <property>
      <name>xoffset</name>
      <value type="gint">0</value>
    </property>
    <property>
      <name>yoffset</name>
      <value type="gint">0</value>
    </property>
    <property>
      <name>xres</name>
      <value type="gdouble">2.835</value>
    </property>
    <property>
      <name>yres</name>
      <value type="gdouble">2.835</value>
    </property>
    <property>
      <name>vips-loader</name>
      <value type="VipsRefString">pngload</value>
    </property>
    <property>
      <name>vips-sequential</name>
      <value type="gint">1</value>
    </property>
  </properties>
</image>
